//! One DQN learning step (the paper's Eq. 2 on a minibatch, then Adam and the soft target
//! update), on the engine's [`QNet`].

use crate::nn::{Adam, QNet, row_max, soft_update};

use super::loss::{
    TdLoss, advantage_learning_targets, margin_loss, td_loss_weighted, td_targets,
    td_targets_general,
};

/// One batch of transitions for [`train_step`].
#[derive(Clone, Copy, Debug)]
pub struct Batch<'a> {
    /// `n × C×H×W` observations.
    pub obs: &'a [f32],
    /// Taken action per transition, `0..num_actions`.
    pub actions: &'a [usize],
    pub rewards: &'a [f32],
    /// `n × C×H×W` next observations.
    pub next_obs: &'a [f32],
    /// Episode ended with this transition (no bootstrap).
    pub dones: &'a [bool],
    /// Per transition: its action came from a demonstrator, so the large-margin loss
    /// ([`margin_loss`]) applies to it. Empty: no demonstrations.
    pub expert: &'a [bool],
}

/// Settings of one learning step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepConfig {
    /// Discount γ.
    pub gamma: f32,
    /// Soft-update rate τ.
    pub tau: f32,
    pub loss: TdLoss,
    /// Margin `l` of the large-margin loss on expert transitions (DQfD; 0.8 there).
    pub margin: f32,
    /// Weight λ of the large-margin loss; 0 switches it off (the paper has none).
    pub margin_weight: f32,
    /// Ours: Double DQN targets (`learning.double_dqn`).
    pub double_dqn: bool,
    /// Ours: hard target updates (`learning.target_update_every > 0`): no soft update; the
    /// caller says when to copy θᵖ into θᵗ ([`StepExtras::sync_target`]).
    pub hard_target: bool,
    /// Ours: the advantage-learning weight α (`learning.advantage_learning`); 0: off.
    pub advantage_learning: f32,
}

impl Default for StepConfig {
    /// The benchmark script's step: γ = 0.99, τ = 0.001, squared error.
    fn default() -> Self {
        StepConfig {
            gamma: 0.99,
            tau: 0.001,
            loss: TdLoss::Squared,
            margin: 0.8,
            margin_weight: 0.0,
            double_dqn: false,
            hard_target: false,
            advantage_learning: 0.0,
        }
    }
}

/// What one learning step reports.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepStats {
    /// Loss before the update: TD loss, plus the weighted margin loss when it is on.
    pub loss: f32,
    /// Mean over the batch of `max_a Q_primary(obs, a)` before the update.
    pub mean_max_q: f32,
}

/// Reusable buffers of [`train_step`] (targets, loss gradient), so a step does not allocate.
#[derive(Default)]
pub struct StepBuffers {
    y: Vec<f32>,
    dq: Vec<f32>,
    next_actions: Vec<usize>,
    td_errors: Vec<f32>,
}

impl StepBuffers {
    /// The TD errors `Q(x_i, a_i) − y_i` of the last step's transitions, before its update
    /// (prioritized replay's new priorities).
    pub fn td_errors(&self) -> &[f32] {
        &self.td_errors
    }
}

/// What a step needs beyond the [`Batch`] for the extensions (ours), in [`train_step_with`].
#[derive(Clone, Copy, Debug, Default)]
pub struct StepExtras<'a> {
    /// Per transition, the bootstrap discount γ^h of its n-step return; empty: γ for all.
    pub discounts: &'a [f32],
    /// With `hard_target`: copy θᵖ into θᵗ after this step.
    pub sync_target: bool,
    /// Per transition, the weight of its loss (prioritized replay's importance-sampling
    /// weights); empty: all 1.
    pub weights: &'a [f32],
}

/// One DQN learning step, exactly as the benchmark script's `train_step`:
/// 1. `y = r + γ (1 − done) max_a Q_target(next_obs)` (target forward);
/// 2. `Q = Q_primary(obs)`, loss on the taken actions (Eq. 2), `dQ`, plus the large-margin loss
///    on expert transitions when `cfg.margin_weight > 0`;
/// 3. zero the gradient, backward;
/// 4. Adam step on the primary parameters;
/// 5. soft update of the target: `θ_t ← (1 − τ) θ_t + τ θ_p`.
pub fn train_step(
    primary: &mut QNet,
    target: &mut QNet,
    adam: &mut Adam,
    batch: &Batch<'_>,
    cfg: &StepConfig,
    bufs: &mut StepBuffers,
) -> StepStats {
    train_step_with(
        primary,
        target,
        adam,
        batch,
        &StepExtras::default(),
        cfg,
        bufs,
    )
}

/// [`train_step`] with the extensions (ours, each off by default): Double DQN targets
/// (`cfg.double_dqn`: the next action is the primary network's argmax, valued by the target
/// network), per-transition discounts of n-step returns (`extras.discounts`), and hard target
/// updates (`cfg.hard_target`: no soft update; θᵗ ← θᵖ when `extras.sync_target`), and the
/// advantage-learning targets (`cfg.advantage_learning` > 0: [`advantage_learning_targets`]
/// with the target network's values of `obs`), and per-transition loss weights
/// (`extras.weights`, prioritized replay). With all off it is [`train_step`], bit for bit. The
/// TD errors are left in `bufs` ([`StepBuffers::td_errors`]).
pub fn train_step_with(
    primary: &mut QNet,
    target: &mut QNet,
    adam: &mut Adam,
    batch: &Batch<'_>,
    extras: &StepExtras<'_>,
    cfg: &StepConfig,
    bufs: &mut StepBuffers,
) -> StepStats {
    let n = batch.actions.len();
    let na = primary.num_actions();
    bufs.y.resize(bufs.y.len().max(n), 0.0);
    bufs.dq.resize(bufs.dq.len().max(n * na), 0.0);
    if cfg.double_dqn {
        // Before the forward on `obs`, whose activations the backward pass needs.
        let q_primary_next = primary.forward(batch.next_obs, n);
        bufs.next_actions.clear();
        bufs.next_actions
            .extend(q_primary_next.chunks_exact(na).map(crate::nn::argmax));
    }
    let q_next = target.forward(batch.next_obs, n);
    if !cfg.double_dqn && extras.discounts.is_empty() {
        td_targets(
            q_next,
            na,
            batch.rewards,
            batch.dones,
            cfg.gamma,
            &mut bufs.y,
        );
    } else {
        let chosen = cfg.double_dqn.then_some(&bufs.next_actions[..]);
        td_targets_general(
            q_next,
            na,
            batch.rewards,
            batch.dones,
            extras.discounts,
            cfg.gamma,
            chosen,
            &mut bufs.y,
        );
    }
    if cfg.advantage_learning > 0.0 {
        // The target network's values of the experiences' own states, after `q_next` is read
        // (the forward reuses its buffers).
        let q_here = target.forward(batch.obs, n);
        advantage_learning_targets(
            q_here,
            na,
            batch.actions,
            cfg.advantage_learning,
            &mut bufs.y,
        );
    }
    let q = primary.forward(batch.obs, n);
    let mut loss = td_loss_weighted(
        q,
        na,
        batch.actions,
        &bufs.y,
        cfg.loss,
        extras.weights,
        &mut bufs.dq,
        Some(&mut bufs.td_errors),
    );
    if cfg.margin_weight > 0.0 && !batch.expert.is_empty() {
        loss += margin_loss(
            q,
            na,
            batch.actions,
            batch.expert,
            cfg.margin,
            cfg.margin_weight,
            &mut bufs.dq,
        );
    }
    let mut sum_max = 0.0f32;
    for row in q.chunks_exact(na) {
        sum_max += row_max(row);
    }
    primary.zero_grad();
    primary.backward(batch.obs, n, &bufs.dq[..n * na]);
    let (params, grad) = primary.params_and_grad();
    adam.step(params, grad);
    if !cfg.hard_target {
        soft_update(target.params_mut(), primary.params(), cfg.tau);
    } else if extras.sync_target {
        target.params_mut().copy_from_slice(primary.params());
    }
    StepStats {
        loss,
        mean_max_q: sum_max / n as f32,
    }
}
