//! Contract: charts (`rearrange::report::plots`) draw valid PNGs of the requested size with the
//! series, bands and reference lines where the data puts them; seeds are combined as mean and
//! min–max range; Fig. 5 yields four figures.

use rearrange::dqn::metrics::{EpisodeRow, EvalRow};
use rearrange::render::Image;
use rearrange::report::plots::{Chart, Group, HLine, Series, fig5, mean_and_range};

fn count(img: &Image, c: [u8; 3]) -> usize {
    img.data.chunks_exact(3).filter(|p| *p == c).count()
}

#[test]
fn line_chart_with_band_and_reference_line() {
    let red = [214, 39, 40];
    let grey = [60, 60, 60];
    let chart = Chart {
        title: "T".into(),
        x_label: "X".into(),
        y_label: "Y".into(),
        series: vec![Series {
            label: "A".into(),
            color: red,
            x: vec![0.0, 10.0],
            y: vec![0.0, 1.0],
            band: Some((vec![-0.1, 0.8], vec![0.1, 1.0])),
        }],
        hlines: vec![HLine {
            label: "H".into(),
            y: 0.5,
            color: grey,
        }],
        y_range: Some((0.0, 1.0)),
    };
    let img = chart.draw(400, 300);
    let png = img.encode_png();
    let back = Image::decode_png(&png).unwrap();
    assert_eq!((back.width, back.height), (400, 300));
    assert_eq!(back, img);
    assert!(count(&img, red) > 200, "the line");
    assert!(count(&img, [245, 201, 202]) > 200, "the tinted band");
    // The reference line at y = 0.5 lies half-way down the plot area (rows 50..250).
    let rows: Vec<usize> = (0..300)
        .filter(|&y| (75..330).any(|x| img.pixel(x, y) == grey))
        .collect();
    assert!(rows.iter().all(|&y| (148..=152).contains(&y)), "{rows:?}");
    assert!(!rows.is_empty());
}

#[test]
fn seeds_combine_as_mean_and_range() {
    let (m, lo, hi) = mean_and_range(&[vec![1.0, 2.0, 9.0], vec![3.0, f64::NAN]]);
    assert_eq!(m, vec![2.0, 2.0]);
    assert_eq!(lo, vec![1.0, 2.0]);
    assert_eq!(hi, vec![3.0, 2.0]);
}

fn episode_row(k: u32, ratio: f64) -> EpisodeRow {
    EpisodeRow {
        episode: k,
        steps: 10,
        outcome: "success".into(),
        episode_return: 1.0,
        p_exploit: 0.5,
        demo: false,
        exploit_actions: 5,
        stored: 10,
        buffer_len: 10 * k,
        buffer_success_ratio: ratio,
        rounds: 0,
        learning_steps: 0,
        mean_loss: None,
        mean_max_q: None,
        wall_time_s: 0.0,
    }
}

fn eval_row(k: u32, obstacles: u32, rate: f64) -> EvalRow {
    EvalRow {
        episode: k,
        obstacles,
        scenes: 10,
        successes: (rate * 10.0) as u32,
        success_rate: rate,
        wilson_low: 0.0,
        wilson_high: 1.0,
        mean_steps_success: Some(30.0),
        collisions: 0,
        tool_out_of_bounds: 0,
        object_out_of_bounds: 0,
        timeouts: 0,
        mean_return: 0.0,
        wall_time_s: 0.0,
    }
}

#[test]
fn fig5_draws_four_figures() {
    let g = Group {
        label: "A".into(),
        metrics: vec![
            (1..=50).map(|k| episode_row(k, k as f64 / 50.0)).collect(),
            (1..=40).map(|k| episode_row(k, 0.5)).collect(),
        ],
        eval: vec![
            vec![
                eval_row(10, 2, 0.2),
                eval_row(20, 2, 0.6),
                eval_row(20, 3, 0.3),
            ],
            vec![eval_row(10, 2, 0.4), eval_row(20, 2, 0.8)],
        ],
        final_eval: vec![],
    };
    let figs = fig5(&[g], Some(25.0), Some(20.0), 500, 320);
    for f in &figs {
        assert_eq!((f.width, f.height), (500, 320));
        let blue = count(f, [31, 119, 180]);
        assert!(
            blue > 50,
            "the first configuration's colour is drawn ({blue} px)"
        );
    }
}

/// Fig. 5 (d) takes a run's final evaluation where it has one (all obstacle counts it covers),
/// and the last `eval.csv` row of a count otherwise; seeds are averaged.
#[test]
fn final_evaluations_take_precedence_in_fig5d() {
    let summary = |obstacles: usize, success_rate: f64| rearrange::eval::Summary {
        obstacles,
        success_rate,
        ..Default::default()
    };
    let with_final = Group {
        label: "F".into(),
        metrics: vec![vec![episode_row(1, 0.1)]],
        eval: vec![vec![eval_row(10, 2, 0.2)]],
        final_eval: vec![vec![summary(2, 0.5), summary(4, 0.25)]],
    };
    let without = Group {
        label: "E".into(),
        metrics: vec![vec![episode_row(1, 0.1)], vec![episode_row(1, 0.1)]],
        eval: vec![
            vec![eval_row(10, 2, 0.2), eval_row(20, 2, 0.4)],
            vec![eval_row(10, 2, 0.6)],
        ],
        final_eval: vec![],
    };
    let bars = rearrange::report::plots::final_success_bars(&[with_final, without]);
    let names: Vec<&str> = bars.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["2 OBSTACLES", "4 OBSTACLES"]);
    assert_eq!(
        bars[0].1,
        vec![0.5, 0.5],
        "final 0.5; mean of last rows 0.4 and 0.6"
    );
    assert_eq!(bars[1].1, vec![0.25, 0.0]);
}
