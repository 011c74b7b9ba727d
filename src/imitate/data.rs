//! The data set D: labelled states, their left-right mirror, and `data.jsonl` on disk.

use std::path::Path;

use crate::sim::SimState;
use serde::{Deserialize, Serialize};

use super::*;

/// One labelled state of the data set; one line of a run's [`DATA_FILE`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Labelled {
    /// The state (rendered when sampled).
    pub state: SimState,
    /// The planner's action there (0-based).
    pub action: u8,
    /// Bit mask of the actions that count as right there (bit `a` for action `a`): every first
    /// action of a shortest plan with `label_ties`, otherwise `1 << action`.
    pub shortest: u8,
    /// Bit mask of the actions the fatal-action term pushes down there: those that would end
    /// the episode in failure at once ([`fatal_actions`]), and with `fatal_lookahead`, on a
    /// rollout state, its dead ends too ([`crate::eval::planner::Asked::dead_ends`]).
    pub fatal: u8,
    /// `true` for a state the network reached itself (a DAgger label), `false` for a
    /// demonstration state.
    pub on_policy: bool,
}

impl Labelled {
    /// The labelled state of the scene mirrored left-right ([`SimState::mirrored`]), its
    /// action and masks mapped by [`crate::sim::Action::mirrored`] (`mirror_augment`).
    pub fn mirrored(&self) -> Labelled {
        Labelled {
            state: self.state.mirrored(),
            action: crate::sim::Action::from_index(usize::from(self.action))
                .expect("labels are actions 0..5 (load_data checks)")
                .mirrored()
                .index() as u8,
            shortest: mirror_mask(self.shortest),
            fatal: mirror_mask(self.fatal),
            on_policy: self.on_policy,
        }
    }
}

/// An action bit mask (bit `a` for action `a`) with every action replaced by its mirror image
/// ([`crate::sim::Action::mirrored`]): bit `a` moves to bit `4 − a`.
pub fn mirror_mask(mask: u8) -> u8 {
    crate::sim::Action::ALL
        .iter()
        .filter(|a| mask >> a.index() & 1 == 1)
        .fold(0, |m, a| m | 1 << a.mirrored().index())
}

/// Writes `data` to `path` as [`DATA_FILE`] does, atomically.
pub fn save_data(path: &Path, data: &[Labelled]) -> std::io::Result<()> {
    use std::io::Write;
    crate::util::atomic::write_atomic_with(path, |w| {
        for l in data {
            serde_json::to_writer(&mut *w, l)?;
            w.write_all(b"\n")?;
        }
        Ok(())
    })
}

/// Reads a data set written by [`save_data`] (a run's [`DATA_FILE`]), checking every line: the
/// action in `0..5`, the masks within the 5 actions and the label's own bit in `shortest`.
/// Errors name the file and the line. Whether the states fit the run's task is checked by
/// [`run_from`].
pub fn load_data(path: &Path) -> Result<Vec<Labelled>, ImitateError> {
    use std::io::BufRead;
    let err = |reason: String| ImitateError::Data {
        path: path.to_path_buf(),
        reason,
    };
    let file = std::fs::File::open(path).map_err(|e| err(e.to_string()))?;
    let all = (1u8 << crate::sim::NUM_ACTIONS) - 1;
    let mut data = Vec::new();
    for (i, line) in std::io::BufReader::new(file).lines().enumerate() {
        let line = line.map_err(|e| err(format!("line {}: {e}", i + 1)))?;
        let l: Labelled =
            serde_json::from_str(&line).map_err(|e| err(format!("line {}: {e}", i + 1)))?;
        let bad = |field: &str, allowed: &str| {
            err(format!("line {}: field {field} must be {allowed}", i + 1))
        };
        if usize::from(l.action) >= crate::sim::NUM_ACTIONS {
            return Err(bad("action", "in 0..=4"));
        }
        if l.shortest & !all != 0 || l.shortest >> l.action & 1 == 0 {
            return Err(bad(
                "shortest",
                "a mask of actions 0..=4 (in 1..=31) with the bit of `action` set",
            ));
        }
        if l.fatal & !all != 0 {
            return Err(bad("fatal", "a mask of actions 0..=4 (in 0..=31)"));
        }
        data.push(l);
    }
    Ok(data)
}
