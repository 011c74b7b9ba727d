//! Contract of the training logs (`rearrange::dqn::metrics`): `metrics.csv` and `eval.csv`
//! have a fixed header; rows read back equal to what was written (empty cells for missing
//! values); creating never overwrites; resuming keeps exactly the checkpoint's rows, dropping a
//! torn last line and later rows, and refuses a log of another kind or with too few rows.
//! [`BufferSummary`] reads the paper's Fig. 5a claim off the rows: the first episode at which
//! the buffer's success share reached one half, if any.

use rearrange::dqn::metrics::{
    BufferSummary, CsvLog, CsvLogError, EpisodeRow, EvalRow, read_rows, share_after,
};
use std::fs;
use std::io::Write;
use std::path::PathBuf;

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rearrange-metrics-{name}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    dir
}

fn row(episode: u32) -> EpisodeRow {
    EpisodeRow {
        episode,
        steps: 40 + episode,
        outcome: if episode.is_multiple_of(2) {
            "success".into()
        } else {
            "collision".into()
        },
        episode_return: 0.125 * episode as f32,
        p_exploit: 1.0 / 3.0,
        demo: episode == 2,
        exploit_actions: episode,
        stored: 40,
        buffer_len: 40 * episode,
        buffer_success_ratio: 0.3,
        rounds: episode % 3,
        learning_steps: 8 * (episode % 3),
        mean_loss: (!episode.is_multiple_of(3)).then_some(0.015625),
        mean_max_q: (!episode.is_multiple_of(3)).then_some(-0.1),
        wall_time_s: 1.5 * f64::from(episode),
    }
}

#[test]
fn header_and_round_trip() {
    let dir = temp_dir("roundtrip");
    let path = dir.join("metrics.csv");
    let mut log = CsvLog::<EpisodeRow>::create(&path).unwrap();
    let rows: Vec<EpisodeRow> = (1..=4).map(row).collect();
    for r in &rows {
        log.append(r).unwrap();
    }
    assert_eq!(log.rows(), 4);
    let text = fs::read_to_string(&path).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "episode,steps,outcome,episode_return,p_exploit,demo,exploit_actions,stored,buffer_len,\
         buffer_success_ratio,rounds,learning_steps,mean_loss,mean_max_q,wall_time_s"
    );
    // Episode 3 had no learning step: empty loss and max-Q cells.
    assert_eq!(
        lines.nth(2).unwrap(),
        "3,43,collision,0.375,0.3333333333333333,false,3,40,120,0.3,0,0,,,4.5"
    );
    assert_eq!(read_rows::<EpisodeRow>(&path).unwrap(), rows);
    // A log from before the `demo` column reads with `demo = false`.
    let old = dir.join("old-metrics.csv");
    let without_demo: String = text
        .lines()
        .map(|l| {
            let mut cells: Vec<&str> = l.split(',').collect();
            cells.remove(5);
            cells.join(",") + "\n"
        })
        .collect();
    fs::write(&old, without_demo).unwrap();
    let old_rows = read_rows::<EpisodeRow>(&old).unwrap();
    assert_eq!(old_rows.len(), 4);
    assert!(old_rows.iter().all(|r| !r.demo));
    assert_eq!(old_rows[2], rows[2], "row 3 was not a demonstration");
    // Never overwrites.
    assert!(matches!(
        CsvLog::<EpisodeRow>::create(&path),
        Err(CsvLogError::Io { .. })
    ));
    assert_eq!(read_rows::<EpisodeRow>(&path).unwrap(), rows);
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn resume_cuts_back_to_the_checkpoint() {
    let dir = temp_dir("resume");
    let path = dir.join("metrics.csv");
    let mut log = CsvLog::<EpisodeRow>::create(&path).unwrap();
    for k in 1..=5 {
        log.append(&row(k)).unwrap();
    }
    drop(log);
    // A crash in the middle of row 6.
    fs::OpenOptions::new()
        .append(true)
        .open(&path)
        .unwrap()
        .write_all(b"6,46,succ")
        .unwrap();
    let mut log = CsvLog::<EpisodeRow>::resume(&path, 3).unwrap();
    assert_eq!(log.rows(), 3);
    assert_eq!(
        read_rows::<EpisodeRow>(&path).unwrap(),
        (1..=3).map(row).collect::<Vec<_>>()
    );
    log.append(&row(4)).unwrap();
    assert_eq!(
        read_rows::<EpisodeRow>(&path).unwrap(),
        (1..=4).map(row).collect::<Vec<_>>()
    );
    drop(log);
    // Keeping every complete row drops only the torn line.
    fs::OpenOptions::new()
        .append(true)
        .open(&path)
        .unwrap()
        .write_all(b"5,4")
        .unwrap();
    CsvLog::<EpisodeRow>::resume(&path, 4).unwrap();
    assert_eq!(read_rows::<EpisodeRow>(&path).unwrap().len(), 4);
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn resume_refuses_mismatched_logs() {
    let dir = temp_dir("mismatch");
    let path = dir.join("eval.csv");
    let mut log = CsvLog::<EvalRow>::create(&path).unwrap();
    log.append(&EvalRow {
        episode: 1000,
        scenes: 300,
        successes: 255,
        ..EvalRow::default()
    })
    .unwrap();
    drop(log);
    let before = fs::read(&path).unwrap();
    // Another row type.
    assert!(matches!(
        CsvLog::<EpisodeRow>::resume(&path, 0),
        Err(CsvLogError::Mismatch { .. })
    ));
    // More rows than the file has.
    match CsvLog::<EvalRow>::resume(&path, 2) {
        Err(e @ CsvLogError::Mismatch { .. }) => assert!(e.to_string().contains("eval.csv"), "{e}"),
        other => panic!("expected a mismatch, got {:?}", other.map(|l| l.rows())),
    }
    // A failed resume leaves the file as it was.
    assert_eq!(fs::read(&path).unwrap(), before);
    // A kept row that does not parse.
    fs::write(
        &path,
        format!(
            "{}x,y\n",
            String::from_utf8_lossy(&before)
                .lines()
                .next()
                .unwrap()
                .to_owned()
                + "\n"
        ),
    )
    .unwrap();
    assert!(matches!(
        CsvLog::<EvalRow>::resume(&path, 1),
        Err(CsvLogError::Mismatch { .. })
    ));
    assert!(matches!(
        CsvLog::<EvalRow>::resume(&dir.join("missing.csv"), 0),
        Err(CsvLogError::Io { .. })
    ));
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn buffer_summary_finds_the_first_half_share() {
    let shares = [0.0, 0.2, 0.49, 0.5, 0.7, 0.45];
    let rows: Vec<EpisodeRow> = shares
        .iter()
        .enumerate()
        .map(|(i, &share)| EpisodeRow {
            buffer_success_ratio: share,
            ..row(i as u32 + 1)
        })
        .collect();
    let s = BufferSummary::of(&rows);
    assert_eq!(s.episodes, 6);
    // row() makes the even episodes successes.
    assert_eq!(s.successes, 3);
    assert_eq!(s.first_half_share, Some(4));
    assert_eq!(s.max_share, 0.7);
    assert_eq!(s.max_share_episode, Some(5));
    assert_eq!(s.final_share, 0.45);
    assert_eq!(share_after(&rows, 3), Some(0.49));
    assert_eq!(share_after(&rows, 7), None);
    // learning_steps 8·(k mod 3) for k = 1..=6: 8, 16, 0, 8, 16, 0.
    assert_eq!(s.learning_steps, 48);

    let never = BufferSummary::of(&rows[..3]);
    assert_eq!(never.first_half_share, None);
    assert_eq!(never.max_share, 0.49);
    assert_eq!(never.max_share_episode, Some(3));
    // A share that never rises: the first episode holds the largest.
    let flat = BufferSummary::of(&rows[..1]);
    assert_eq!((flat.max_share, flat.max_share_episode), (0.0, Some(1)));
    assert_eq!(BufferSummary::of(&[]), BufferSummary::default());
}
