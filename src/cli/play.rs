//! `rearrange play`: the task as a terminal game (paper Fig. 5c's human subject). The screen
//! shows exactly the agent's 128×128 observation (through `--camera`: by default the shipped
//! model's top-down view) in truecolor half blocks (one character cell = two pixels stacked),
//! the key map, the step counter and the last outcome. Episodes use the evaluation scenes of
//! `eval` and are recorded as `eval --episodes-jsonl` lines.
//!
//! The terminal is restored on every exit path: normal end, the quit keys, Ctrl-C (delivered as
//! a key in raw mode), errors (a guard's `Drop`) and panics (a panic hook restores it first).

use std::io::{IsTerminal, Write};
use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::Args;
use crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
use crossterm::{cursor, execute, queue, terminal};

use rearrange::eval::{Distribution, eval_scenes, outcome_name, summarize};
use rearrange::play::{Command, Game, KEY_HELP, Key, command, half_blocks};
use rearrange::sim::EnvConfig;
use rearrange::util::write_atomic;

/// Arguments of `rearrange play`.
#[derive(Debug, Args)]
pub struct PlayArgs {
    /// Obstacles per scene (test distribution, as `eval`).
    #[arg(long, default_value_t = 2, value_name = "N")]
    pub obstacles: usize,
    /// Episodes to play (the first K evaluation scenes).
    #[arg(long, default_value_t = 10, value_name = "K")]
    pub episodes: usize,
    /// Evaluation seed (the same scenes as `eval --seed`).
    #[arg(long, default_value_t = 0, value_name = "S")]
    pub seed: u64,
    /// The camera the player sees through: by default the shipped model's (top-down), so that
    /// human and agent are compared on the same observation; `oblique` is the paper's view.
    #[arg(long, value_enum, default_value_t = super::common::CameraChoice::TopDown)]
    pub camera: super::common::CameraChoice,
    /// Append-free record of the finished episodes (JSON lines, as `eval --episodes-jsonl`).
    #[arg(long, value_name = "FILE.jsonl")]
    pub out: Option<PathBuf>,
}

/// Puts the terminal back (raw mode off, main screen, cursor shown). Safe to call twice.
fn restore_terminal() {
    let _ = terminal::disable_raw_mode();
    let _ = execute!(
        std::io::stdout(),
        terminal::LeaveAlternateScreen,
        cursor::Show
    );
}

/// Restores the terminal when dropped (errors and early returns).
struct TerminalGuard;

impl Drop for TerminalGuard {
    fn drop(&mut self) {
        restore_terminal();
    }
}

fn key_of(ev: &event::KeyEvent) -> Option<Key> {
    if ev.modifiers.contains(KeyModifiers::CONTROL) && ev.code == KeyCode::Char('c') {
        return Some(Key::CtrlC);
    }
    Some(match ev.code {
        KeyCode::Left => Key::Left,
        KeyCode::Right => Key::Right,
        KeyCode::Up => Key::Up,
        KeyCode::Esc => Key::Esc,
        KeyCode::Char(c) => Key::Char(c),
        _ => return None,
    })
}

fn draw(game: &mut Game, status: &str) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    queue!(out, cursor::MoveTo(0, 0))?;
    out.write_all(half_blocks(&game.observation()).as_bytes())?;
    write!(
        out,
        "\x1b[0mepisode {}/{}   step {:>3}   {}\x1b[K\r\n",
        (game.episode() + 1).min(game.episodes()),
        game.episodes(),
        game.steps(),
        status
    )?;
    for (keys, what) in KEY_HELP {
        write!(out, "  {keys:<11} {what}\x1b[K\r\n")?;
    }
    out.flush()?;
    Ok(())
}

/// Runs `rearrange play`.
pub fn run(args: PlayArgs) -> anyhow::Result<()> {
    if !std::io::stdin().is_terminal() || !std::io::stdout().is_terminal() {
        bail!(
            "rearrange play needs an interactive terminal (stdin and stdout are not both a terminal)"
        );
    }
    if args.obstacles > 4 {
        bail!("--obstacles {}: must lie in 0..=4", args.obstacles);
    }
    if !(1..=10_000).contains(&args.episodes) {
        bail!("--episodes {}: must lie in 1..=10000", args.episodes);
    }
    let env_cfg = EnvConfig::default();
    let scenes = eval_scenes(
        args.seed,
        args.episodes,
        args.obstacles,
        Distribution::Test,
        &env_cfg.scenes,
    );
    let mut game = Game::new(scenes, env_cfg, args.camera.view())?;

    // The panic hook restores the terminal before the message is printed.
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        restore_terminal();
        default_hook(info);
    }));
    terminal::enable_raw_mode().context("cannot switch the terminal to raw mode")?;
    let guard = TerminalGuard;
    execute!(
        std::io::stdout(),
        terminal::EnterAlternateScreen,
        cursor::Hide,
        terminal::Clear(terminal::ClearType::All)
    )?;
    let mut status = String::from("push the blue cube onto the green target");
    while !game.finished() {
        draw(&mut game, &status)?;
        let Event::Key(ev) = event::read()? else {
            continue;
        };
        if ev.kind != KeyEventKind::Press {
            continue;
        }
        match key_of(&ev).and_then(command) {
            Some(Command::Quit) => break,
            Some(Command::Act(a)) => {
                if let Some(r) = game.act(a)? {
                    status = format!(
                        "episode {} ended: {} after {} actions",
                        r.scene + 1,
                        outcome_name(r.outcome).replace('_', " "),
                        r.steps
                    );
                }
            }
            None => {}
        }
    }
    drop(guard);

    let records = game.records();
    let s = summarize(args.obstacles, records);
    println!(
        "played {} episode(s) through the {} camera: {} successes ({:.1} %), mean actions of successes {}",
        s.scenes,
        args.camera.view().name(),
        s.successes,
        100.0 * s.success_rate,
        s.mean_steps_success
            .map_or("-".into(), |m| format!("{m:.1}"))
    );
    if let Some(path) = &args.out {
        write_atomic(path, game.records_jsonl().as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
        println!("wrote {}", path.display());
    }
    Ok(())
}
