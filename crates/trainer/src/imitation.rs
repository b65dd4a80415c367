//! Imitation warm start (docs/model.md §8): before PPO, the policy learns a teacher's moves and
//! the value net the returns of the episodes the teacher leads. Behaviour cloning with DAgger's
//! mixing: the teacher labels every state, and a share of the moves actually played are the
//! student's own, so that it also learns the teacher's answer in the states its own mistakes
//! lead to.

use crate::{add_cross_entropy, scenarios, teacher_policies, Learner, Rollout, Trainer};
use argus_core::{
    Action, ActionSelection, MetricsSummary, MissionConfig, Policy, PolicyFactory, VecMission,
};
use argus_nn::{softmax, Adam, Net, Workspace, ACTIONS};
use rand::seq::SliceRandom;
use rand::Rng as _;
use serde::{Deserialize, Serialize};

/// Offset of the imitation missions' seeds from the training missions' seeds, so that the two
/// phases never play the same episode.
pub const IMITATION_SEED_OFFSET: u64 = 1_000_000;

/// Settings of the imitation phase.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImitationConfig {
    /// Name of the teacher (for the records; the caller supplies the policy itself).
    pub teacher: String,
    /// Episodes in all.
    pub episodes: u64,
    /// Episodes collected per round (one round: collect, then train on what was collected).
    pub envs: usize,
    /// Passes over each round's samples.
    pub epochs: u32,
    /// Adam learning rate of both nets during imitation (PPO's optimisers start afresh after).
    pub lr: f64,
    /// Probability that the move played is the student's own sample instead of the teacher's.
    pub student_share: f64,
}

impl ImitationConfig {
    /// Checks every field; the error names the field and its allowed range.
    pub fn validate(&self) -> Result<(), String> {
        if self.episodes == 0 {
            return Err(format!("episodes is {}, must be >= 1", self.episodes));
        }
        if self.envs == 0 {
            return Err(format!("envs is {}, must be >= 1", self.envs));
        }
        if self.epochs == 0 {
            return Err(format!("epochs is {}, must be >= 1", self.epochs));
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return Err(format!("lr is {}, must be finite and > 0", self.lr));
        }
        if !(0.0..=1.0).contains(&self.student_share) {
            return Err(format!(
                "student_share is {}, must be in [0, 1]",
                self.student_share
            ));
        }
        Ok(())
    }
}

/// Figures of one imitation round.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct ImitationStats {
    /// Imitation episodes done after this round.
    pub episodes: u64,
    /// Share of this round's states where the student's most probable move, before the round's
    /// training, was the teacher's.
    pub agreement: f64,
    /// Mean cross-entropy of the teacher's moves under the student, over the round's
    /// minibatches.
    pub cross_entropy: f64,
    /// Mean squared return error of the value net over the round's minibatches.
    pub value_loss: f64,
    /// Mean eta of the round's episodes (the mixed play, not the teacher alone).
    pub eta: f64,
    /// Mean sigma of the round's episodes.
    pub sigma: f64,
    /// Mean beta of the round's episodes.
    pub beta: f64,
}

/// The imitation phase's own optimisers and progress.
pub struct Imitation {
    /// Its settings.
    pub config: ImitationConfig,
    /// The policy's and the value net's optimisers, made at the first round for the
    /// trainer's nets.
    optimisers: Option<(Adam, Adam)>,
    episodes_done: u64,
}

impl Imitation {
    /// A fresh phase; `config` must be valid.
    pub fn new(config: ImitationConfig) -> Result<Self, String> {
        config.validate()?;
        Ok(Self {
            optimisers: None,
            config,
            episodes_done: 0,
        })
    }

    /// Whether every imitation episode has been played.
    pub fn is_done(&self) -> bool {
        self.episodes_done >= self.config.episodes
    }

    /// The mission of the next round: the trainer's draw across its ranges, keyed by the
    /// imitation episodes done so far, on seeds offset by [`IMITATION_SEED_OFFSET`].
    fn round_mission(&self, trainer: &Trainer) -> MissionConfig {
        let mut base = trainer.mission.clone();
        base.seed = base
            .seed
            .wrapping_add(IMITATION_SEED_OFFSET)
            .wrapping_add(self.episodes_done);
        scenarios::draw(&base, &trainer.vary, trainer.ppo.seed, self.episodes_done)
    }

    /// One round: collect `envs` episodes with `teacher` labelling every state (and playing
    /// the moves the student does not), then train the policy on the labels by cross-entropy
    /// and the value net on the returns, for `epochs` passes.
    pub fn round(&mut self, trainer: &mut Trainer, teacher: &dyn PolicyFactory) -> ImitationStats {
        let envs = self
            .config
            .envs
            .min((self.config.episodes - self.episodes_done) as usize);
        let mut sim = VecMission::new(self.round_mission(trainer), envs)
            .expect("the trainer validated its mission and ranges");
        let mut teachers = teacher_policies(&sim, teacher);
        let agreement = collect(&mut sim, &mut teachers, trainer, self.config.student_share);
        let (cross_entropy, value_loss) = self.train(trainer);
        self.episodes_done += envs as u64;
        let metrics: Vec<_> = sim.missions().iter().map(|x| x.metrics()).collect();
        let summary = MetricsSummary::of(&metrics);
        ImitationStats {
            episodes: self.episodes_done,
            agreement,
            cross_entropy,
            value_loss,
            eta: summary.eta.mean,
            sigma: summary.sigma.mean,
            beta: summary.beta.mean,
        }
    }

    /// `epochs` passes of shuffled minibatches over the trainer's rollout buffer, the policy
    /// and the value net side by side; returns the mean cross-entropy and value loss.
    fn train(&mut self, trainer: &mut Trainer) -> (f64, f64) {
        let n = trainer.buf.actions.len();
        let mut order: Vec<usize> = (0..n).collect();
        let (mut pol, mut val) = (Learner::default(), Learner::default());
        let (mut pol_grad, mut val_grad) =
            (trainer.policy.zeros_like(), trainer.value.zeros_like());
        let lr = self.config.lr as f32;
        let (policy_opt, value_opt) = self.optimisers.get_or_insert_with(|| {
            (
                Adam::new(&trainer.policy, lr),
                Adam::new(&trainer.value, lr),
            )
        });
        let (mut ce, mut vl, mut batches) = (0.0, 0.0, 0usize);
        for _ in 0..self.config.epochs {
            order.shuffle(&mut trainer.rng);
            for idx in order.chunks(trainer.ppo.minibatch) {
                let buf = &trainer.buf;
                let (policy, value) = (&mut trainer.policy, &mut trainer.value);
                let (c, v) = rayon::join(
                    || pol.imitation_step(policy, policy_opt, &mut pol_grad, buf, idx),
                    || val.value_step(value, value_opt, &mut val_grad, buf, idx),
                );
                ce += c;
                vl += v;
                batches += 1;
            }
        }
        let b = batches.max(1) as f64;
        (ce / b, vl / b)
    }
}

/// Plays every episode of `sim` to its end, writing the observations, the teacher's labels,
/// the rewards, the values and the returns into the trainer's buffer; returns the share of
/// states where the student's most probable move was the teacher's.
fn collect(
    sim: &mut VecMission,
    teachers: &mut [Box<dyn Policy>],
    trainer: &mut Trainer,
    student_share: f64,
) -> f64 {
    let b = sim.agents();
    let steps = sim.config().steps as usize;
    let buf: &mut Rollout = &mut trainer.buf;
    buf.start(sim, steps, b, trainer.ppo.critic);
    let mut ws = Workspace::default();
    let mut probs = vec![0.0; b * ACTIONS];
    let mut labels = vec![Action::STAY; b];
    let mut played = vec![Action::STAY; b];
    let mut agreed = 0usize;
    buf.observe(sim, 0, b);
    for t in 0..steps {
        let obs = buf.obs.inputs().range(t * b, b);
        sim.act_with(teachers, &mut labels);
        trainer.policy.forward_inputs(obs, b, &mut ws);
        softmax(ws.output(), ACTIONS, &mut probs);
        for (i, p) in probs.chunks_exact(ACTIONS).enumerate() {
            let rng = &mut trainer.rng;
            let greedy = ActionSelection::Greedy.choose(p, rng);
            agreed += usize::from(greedy == labels[i]);
            played[i] = if rng.random_bool(student_share) {
                ActionSelection::Sample.choose(p, rng)
            } else {
                labels[i]
            };
            buf.actions.push(labels[i].index() as u8);
        }
        buf.step(sim, &played, t, b);
    }
    buf.evaluate(
        &trainer.value,
        b,
        &trainer.ppo,
        &mut trainer.value_stats,
        &mut ws,
    );
    agreed as f64 / (steps * b).max(1) as f64
}

impl Learner {
    /// Cross-entropy of the labelled moves, `-mean(ln pi(a|o))`; returns it.
    fn imitation_step(
        &mut self,
        net: &mut Net,
        opt: &mut Adam,
        grad: &mut Net,
        buf: &Rollout,
        idx: &[usize],
    ) -> f64 {
        self.gather(buf.obs.inputs(), idx);
        let n = idx.len();
        net.forward(&self.obs, n, &mut self.ws);
        self.probs.resize(n * ACTIONS, 0.0);
        softmax(self.ws.output(), ACTIONS, &mut self.probs);
        self.d_out.resize(n * ACTIONS, 0.0);
        let inv = 1.0 / n as f32;
        let mut loss = 0.0;
        self.d_out.fill(0.0);
        for (j, &k) in idx.iter().enumerate() {
            let p = &self.probs[j * ACTIONS..(j + 1) * ACTIONS];
            let d = &mut self.d_out[j * ACTIONS..(j + 1) * ACTIONS];
            loss += f64::from(add_cross_entropy(p, buf.actions[k] as usize, inv, d));
        }
        grad.fill_zero();
        net.backward(&self.obs, &self.d_out, &mut self.ws, grad);
        opt.step(net, grad);
        loss / n as f64
    }
}
