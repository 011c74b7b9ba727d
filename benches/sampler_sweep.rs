//! Collision rates of pure-exploration episodes, uniform vs informed sampling over a grid of
//! (σ, α, β), on the kinematic probe scenes (`rearrange::dqn::probe`). Not a timing benchmark:
//! it prints a table, from which the sampler defaults were chosen (see `SamplerConfig`).
//!
//! `cargo bench --bench sampler_sweep` (about a minute). Set `SWEEP_EPISODES` to change N.

use rearrange::dqn::probe::KinematicProbe;
use rearrange::dqn::sampler::{ExplorationSampler, InformedSampler, measure_collisions};
use rearrange::dqn::seeds::{Stream, stream};
use rearrange::sim::{Action, Pose};

/// P(move straight into an obstacle) with the tool just touching it (centre distance 3 cm =
/// half cube + tool radius), in front (action 3) and to the right (action 1), with the
/// training scenes' second obstacle far away (it halves the potential through the mean).
fn p_into(s: &InformedSampler) -> (f64, f64) {
    let far = Pose::at(100.0, 100.0);
    let front = s.probabilities(&[Pose::at(25.0, 13.0), far], glam::Vec2::new(25.0, 10.0));
    let side = s.probabilities(&[Pose::at(28.0, 10.0), far], glam::Vec2::new(25.0, 10.0));
    (front[Action::FORWARD.index()], side[Action::RIGHT.index()])
}

fn main() {
    let episodes: u32 = std::env::var("SWEEP_EPISODES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2000);
    let run = |sampler: &ExplorationSampler| {
        let mut env = KinematicProbe::new();
        let mut rng = stream(1, Stream::Explore);
        measure_collisions(&mut env, sampler, episodes, u64::from, &mut rng)
    };
    let u = run(&ExplorationSampler::Uniform);
    println!("episodes {episodes}");
    println!(
        "uniform: collision rate {:.4} ({} of {}), mean actions {:.1}",
        u.collision_rate(),
        u.collisions,
        u.episodes,
        u.actions as f64 / f64::from(u.episodes)
    );
    println!("sigma alpha beta collision_rate mean_actions p_into_front p_into_side");
    for sigma in [2.0, 2.5, 3.0, 3.5, 4.0, 5.0] {
        for skew in [-4.0, -2.0, -1.0, 0.0, 1.0, 2.0, 4.0] {
            for beta in [100.0, 300.0, 1000.0, 2000.0, 3000.0] {
                let informed = InformedSampler { sigma, skew, beta };
                let c = run(&ExplorationSampler::Informed(informed));
                let (front, side) = p_into(&informed);
                println!(
                    "{sigma} {skew} {beta} {:.4} {:.1} {front:.4} {side:.4}",
                    c.collision_rate(),
                    c.actions as f64 / f64::from(c.episodes)
                );
            }
        }
    }
}
