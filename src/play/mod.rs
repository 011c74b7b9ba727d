//! Human play (paper Fig. 5c: "a human subject ... pressing arrow keys"): the game logic of
//! `rearrange play`, kept apart from the terminal so it can be tested without one.
//!
//! The player sees exactly the agent's 128×128 observation, through the camera the game is
//! given (the shipped model's top-down view, or the paper's oblique one), and presses one of
//! five keys for the five actions. Episodes run on the evaluation scenes of `eval` (same seed, same scenes)
//! and are recorded as [`EpisodeRecord`]s, the same JSON lines as `eval --episodes-jsonl`, so
//! [`crate::eval::summarize`] compares human and agent directly.

use std::fmt::Write as _;

use crate::eval::EpisodeRecord;
use crate::pixels::{CameraView, OBS_SIDE, Observer};
use crate::render::Image;
use crate::sim::{Action, Env, EnvConfig, Scene, SceneError};

/// What a key press asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Command {
    /// Take this action.
    Act(Action),
    /// Leave the game (the episodes finished so far are kept).
    Quit,
}

/// A key, as far as the game cares.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Key {
    /// A character key.
    Char(char),
    /// Arrow left.
    Left,
    /// Arrow right.
    Right,
    /// Arrow up.
    Up,
    /// Escape.
    Esc,
    /// Ctrl-C (raw mode delivers it as a key).
    CtrlC,
}

/// The key map shown on screen: (keys, meaning).
pub const KEY_HELP: [(&str, &str); 6] = [
    ("1 D RIGHT", "action 1: right (+X)"),
    ("2 E", "action 2: forward-right"),
    ("3 W UP", "action 3: forward (+Y)"),
    ("4 Q", "action 4: forward-left"),
    ("5 A LEFT", "action 5: left (-X)"),
    ("ESC CTRL-C", "quit"),
];

/// The command of a key, if any.
pub fn command(key: Key) -> Option<Command> {
    let act = |i: usize| Action::from_index(i).map(Command::Act);
    match key {
        Key::Right => act(0),
        Key::Up => act(2),
        Key::Left => act(4),
        Key::Esc | Key::CtrlC => Some(Command::Quit),
        Key::Char(c) => match c.to_ascii_lowercase() {
            '1' | 'd' => act(0),
            '2' | 'e' => act(1),
            '3' | 'w' => act(2),
            '4' | 'q' => act(3),
            '5' | 'a' => act(4),
            _ => None,
        },
    }
}

/// A sequence of episodes on fixed scenes, with their records.
pub struct Game {
    env: Env,
    scenes: Vec<Scene>,
    current: usize,
    actions: Vec<u8>,
    ret: f32,
    records: Vec<EpisodeRecord>,
    observer: Observer,
}

impl Game {
    /// A game over `scenes` (played in order), seen through `view`, starting the first episode.
    pub fn new(
        scenes: Vec<Scene>,
        env_cfg: EnvConfig,
        view: CameraView,
    ) -> Result<Game, SceneError> {
        let observer = Observer::new(view, &env_cfg.scenes.geometry);
        let mut env = Env::new(env_cfg);
        if let Some(first) = scenes.first() {
            env.reset_to(first)?;
        }
        Ok(Game {
            env,
            scenes,
            current: 0,
            actions: Vec::new(),
            ret: 0.0,
            records: Vec::new(),
            observer,
        })
    }

    /// `true` once every scene has been played.
    pub fn finished(&self) -> bool {
        self.current >= self.scenes.len()
    }

    /// Index of the episode being played.
    pub fn episode(&self) -> usize {
        self.current
    }

    /// Episodes in the game.
    pub fn episodes(&self) -> usize {
        self.scenes.len()
    }

    /// Steps taken in the current episode.
    pub fn steps(&self) -> u32 {
        self.env.steps()
    }

    /// The finished episodes.
    pub fn records(&self) -> &[EpisodeRecord] {
        &self.records
    }

    /// Takes `action`; if it ends the episode, records it, starts the next scene and returns
    /// the record. Does nothing once the game is finished.
    pub fn act(&mut self, action: Action) -> Result<Option<EpisodeRecord>, SceneError> {
        if self.finished() {
            return Ok(None);
        }
        let step = self.env.step(action);
        self.ret += step.reward.total;
        self.actions.push(action.index() as u8 + 1);
        let Some(outcome) = step.outcome else {
            return Ok(None);
        };
        let record = EpisodeRecord {
            scene: self.current,
            obstacles: self.scenes[self.current].obstacles.len(),
            outcome,
            steps: self.env.steps(),
            episode_return: self.ret,
            actions: Some(std::mem::take(&mut self.actions)),
        };
        self.records.push(record.clone());
        self.current += 1;
        self.ret = 0.0;
        if let Some(next) = self.scenes.get(self.current) {
            self.env.reset_to(next)?;
        }
        Ok(Some(record))
    }

    /// The agent's observation of the current state.
    pub fn observation(&mut self) -> Image {
        let mut img = Image::new(OBS_SIDE, OBS_SIDE);
        self.observer.hwc(self.env.state(), &mut img);
        img
    }

    /// The records as JSON lines.
    pub fn records_jsonl(&self) -> String {
        let mut out = String::new();
        for r in &self.records {
            out.push_str(&serde_json::to_string(r).expect("records serialise"));
            out.push('\n');
        }
        out
    }
}

/// `img` as terminal text: one character cell per two pixel rows, the upper pixel as the
/// foreground of `▀` (upper half block) and the lower one as the background, in 24-bit colour
/// escapes; each line ends with a colour reset and `\r\n` (raw mode). An odd last row is drawn
/// over black.
pub fn half_blocks(img: &Image) -> String {
    let mut out = String::with_capacity(img.width * img.height * 20);
    for y in (0..img.height).step_by(2) {
        for x in 0..img.width {
            let [r, g, b] = img.pixel(x, y);
            let [r2, g2, b2] = if y + 1 < img.height {
                img.pixel(x, y + 1)
            } else {
                [0, 0, 0]
            };
            let _ = write!(
                out,
                "\x1b[38;2;{r};{g};{b}m\x1b[48;2;{r2};{g2};{b2}m\u{2580}"
            );
        }
        out.push_str("\x1b[0m\r\n");
    }
    out
}
