//! Contract: human play's game logic (`rearrange::play`) maps the documented keys to the five
//! actions and quit, records finished episodes exactly as `eval` does (same outcome, steps,
//! return and actions as running the same actions in the simulator), moves on to the next
//! scene, and draws the observation the agent would see through the chosen camera as truecolor
//! half blocks (two pixel rows per text line).

use glam::Vec2;
use rearrange::eval::summarize;
use rearrange::pixels::CameraView;
use rearrange::play::{Command, Game, Key, command, half_blocks};
use rearrange::render::{Image, Renderer};
use rearrange::sim::{Action, Env, EnvConfig, Outcome, Scene};

#[test]
fn key_map() {
    let act = |i| Some(Command::Act(Action::from_index(i).unwrap()));
    assert_eq!(command(Key::Right), act(0));
    assert_eq!(command(Key::Up), act(2));
    assert_eq!(command(Key::Left), act(4));
    for (i, c) in ['1', '2', '3', '4', '5'].into_iter().enumerate() {
        assert_eq!(command(Key::Char(c)), act(i));
    }
    for (i, c) in ['d', 'e', 'w', 'q', 'a'].into_iter().enumerate() {
        assert_eq!(command(Key::Char(c)), act(i));
        assert_eq!(command(Key::Char(c.to_ascii_uppercase())), act(i));
    }
    assert_eq!(command(Key::Esc), Some(Command::Quit));
    assert_eq!(command(Key::CtrlC), Some(Command::Quit));
    assert_eq!(command(Key::Char('x')), None);
    assert_eq!(command(Key::Char('6')), None);
}

fn straight() -> Scene {
    Scene::with_bodies(
        Vec2::new(25.0, 1.0),
        Vec2::new(25.0, 8.0),
        Vec2::new(25.0, 20.0),
        &[Vec2::new(45.0, 26.0)],
    )
}

#[test]
fn episodes_are_recorded_like_eval() {
    let scenes = vec![straight(), straight()];
    let mut game = Game::new(scenes, EnvConfig::default(), CameraView::TopDown).unwrap();
    assert_eq!(game.episodes(), 2);
    // Episode 1: push forward until it ends.
    let mut record = None;
    while record.is_none() {
        record = game.act(Action::FORWARD).unwrap();
    }
    let r = record.unwrap();
    assert_eq!((r.scene, r.obstacles, r.outcome), (0, 1, Outcome::Success));
    // The same actions in a fresh simulator give the same episode.
    let mut env = Env::new(EnvConfig::default());
    env.reset_to(&straight()).unwrap();
    let mut ret = 0.0f32;
    for _ in 0..r.steps {
        ret += env.step(Action::FORWARD).reward.total;
    }
    assert_eq!(env.outcome(), Some(Outcome::Success));
    assert_eq!(r.episode_return, ret);
    assert_eq!(r.actions.as_deref(), Some(&vec![3u8; r.steps as usize][..]));
    // Episode 2 starts fresh on the next scene; run the tool off the left edge.
    assert_eq!((game.episode(), game.steps()), (1, 0));
    let mut record = None;
    while record.is_none() {
        record = game.act(Action::LEFT).unwrap();
    }
    assert_eq!(record.unwrap().outcome, Outcome::ToolOutOfBounds);
    assert!(game.finished());
    assert_eq!(
        game.act(Action::LEFT).unwrap(),
        None,
        "nothing after the end"
    );
    // JSON lines parse back and summarise like eval's.
    let lines: Vec<rearrange::eval::EpisodeRecord> = game
        .records_jsonl()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines, game.records());
    let s = summarize(1, &lines);
    assert_eq!((s.scenes, s.successes, s.tool_out_of_bounds), (2, 1, 1));
}

#[test]
fn observation_is_the_agents_view_in_half_blocks() {
    // Through either camera, the screen shows what the agent would see of the same state.
    let [oblique, img] = [CameraView::Oblique, CameraView::TopDown].map(|view| {
        let cfg = EnvConfig::default();
        let mut game = Game::new(vec![straight()], cfg.clone(), view).unwrap();
        let mut env = Env::new(cfg.clone());
        env.reset_to(&straight()).unwrap();
        let mut agent = Image::new(128, 128);
        Renderer::new(view.camera(&cfg.scenes.geometry), 128, 128).render(env.state(), &mut agent);
        let seen = game.observation();
        assert_eq!(seen.data, agent.data, "{view:?}");
        seen
    });
    assert_ne!(img.data, oblique.data, "the two views differ");
    assert_eq!((img.width, img.height), (128, 128));
    let text = half_blocks(&img);
    assert_eq!(
        text.matches("\r\n").count(),
        64,
        "one text line per two pixel rows"
    );
    assert_eq!(text.matches('\u{2580}').count(), 128 * 64);
    // A tiny image: the exact escapes.
    let mut tiny = Image::new(1, 3);
    tiny.data = vec![1, 2, 3, 4, 5, 6, 7, 8, 9];
    assert_eq!(
        half_blocks(&tiny),
        "\x1b[38;2;1;2;3m\x1b[48;2;4;5;6m\u{2580}\x1b[0m\r\n\x1b[38;2;7;8;9m\x1b[48;2;0;0;0m\u{2580}\x1b[0m\r\n"
    );
}
