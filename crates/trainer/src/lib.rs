//! PPO for the CMUOMMT policy, read like the paper's Algorithm 1 (docs/model.md §8, Table 1).
//!
//! One shared policy drives every UAV (centralized training, decentralized execution): each
//! update collects `envs` whole episodes from the vectorized simulator, pools the transitions
//! of all UAVs, computes returns bootstrapped with V(o_T) at the time limit, and optimises the
//! clipped surrogate (policy) and the squared return error (value net) with Adam, over
//! shuffled minibatches. The two nets train side by side on the two cores.

pub mod checkpoint;
pub mod imitation;
pub mod net_policy;
mod observations;
pub mod scenarios;
pub mod value_norm;

pub use imitation::{Imitation, ImitationConfig, ImitationStats};
pub use net_policy::NetPolicyFactory;
pub use scenarios::{Varied, VariedError};
pub use value_norm::ReturnStats;

use argus_core::{
    Action, ActionSelection, MetricsSummary, MissionConfig, Policy, PolicyFactory, VecMission,
};
use argus_nn::{softmax, Adam, Inputs, Net, Widths, Workspace, ACTIONS, IN_LEN};
use observations::Observations;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// PPO hyperparameters. Defaults are the paper's Table 1 (and docs/model.md §8).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PpoConfig {
    /// Training episodes in all.
    pub episodes: u64,
    /// Episodes collected per update (the paper updates after every episode).
    pub envs: usize,
    /// Discount factor.
    pub gamma: f64,
    /// GAE lambda of the advantages; 1 gives the paper's Monte Carlo returns bootstrapped
    /// with V(o_T).
    #[serde(default = "paper_gae_lambda")]
    pub gae_lambda: f64,
    /// Clip range epsilon of the surrogate.
    pub clip: f64,
    /// Adam learning rate of the policy.
    pub lr_policy: f64,
    /// Adam learning rate of the value net.
    pub lr_value: f64,
    /// Minibatch size.
    pub minibatch: usize,
    /// Passes over the collected batch for the policy (E_pi).
    pub epochs_policy: u32,
    /// Passes over the collected batch for the value net (E_V).
    pub epochs_value: u32,
    /// Entropy bonus coefficient (0 in the paper).
    pub entropy: f64,
    /// Normalise advantages per update to zero mean and unit variance (off in the paper).
    pub normalize_advantages: bool,
    /// Factor applied to every reward before computing returns (1 in the paper).
    pub reward_scale: f64,
    /// Seed of the trainer's own stream (initial weights, action sampling, shuffling).
    pub seed: u64,
    /// Kickstarting (off by default, docs/model.md §8): the name of the baseline whose moves
    /// the policy loss also pulls towards, by cross-entropy. The caller supplies the policy
    /// itself ([`Trainer::set_teacher`]).
    #[serde(default)]
    pub teacher: Option<String>,
    /// Weight of that cross-entropy at the first PPO episode.
    #[serde(default)]
    pub teacher_weight: f64,
    /// PPO episodes over which the weight falls linearly to 0.
    #[serde(default)]
    pub teacher_episodes: u64,
    /// Kickstart only the episodes of at least this many UAVs (0: every episode): a teacher
    /// for one part of a scenario range, where the reward ranks it above the policy and
    /// training alone drifts away from it.
    #[serde(default)]
    pub teacher_min_uavs: u32,
    /// Kickstart only the missions whose value of one of these swept parameters lies in its
    /// range (any of them; empty, the default: every mission), such as `--vary sweeps`' long
    /// communication ranges beside its many-UAV missions. Applies together with
    /// [`PpoConfig::teacher_min_uavs`].
    #[serde(default)]
    pub teacher_scope: Vec<Varied>,
    /// Anchoring (off by default, docs/model.md §8): the weight of a distillation term,
    /// KL(anchor || policy) of the move probabilities, in the updates whose kickstarting
    /// weight is 0 (all of them without a teacher), the anchor being the policy as PPO
    /// started ([`Trainer::anchor`]): a fine-tune aimed at one part of a scenario range then
    /// keeps its moves on the rest.
    #[serde(default)]
    pub anchor_weight: f64,
    /// What the value net sees (the paper: the UAV's own observation).
    #[serde(default)]
    pub critic: Critic,
    /// Both nets' widths (the paper's unless set; absent in checkpoints from before they
    /// could be set).
    #[serde(default)]
    pub widths: Widths,
    /// Train the value net on standardised targets ([`ReturnStats`]; off in the paper).
    #[serde(default)]
    pub value_norm: bool,
}

/// The value net's input (docs/model.md §8). The policy always sees the UAV's own
/// observation; only training uses the value net.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Critic {
    /// The UAV's own 4 x 21 x 21 observation, as the paper's value net.
    #[default]
    Own,
    /// A centralised critic: the UAV's team view, the whole grid's truth at the same shape
    /// ([`argus_core::World::write_team_views`]).
    Team,
}

impl Critic {
    /// The name `--critic` takes.
    pub fn name(self) -> &'static str {
        match self {
            Critic::Own => "own",
            Critic::Team => "team",
        }
    }
}

impl std::str::FromStr for Critic {
    type Err = String;

    /// The critic of [`Critic::name`] `text`.
    fn from_str(text: &str) -> Result<Self, String> {
        [Critic::Own, Critic::Team]
            .into_iter()
            .find(|c| c.name() == text)
            .ok_or_else(|| format!("`{text}`: the critic is `own` or `team`"))
    }
}

fn paper_gae_lambda() -> f64 {
    1.0
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            episodes: 3000,
            envs: 1,
            gamma: 0.99,
            gae_lambda: paper_gae_lambda(),
            clip: 0.1,
            lr_policy: 5e-5,
            lr_value: 1e-3,
            minibatch: 64,
            epochs_policy: 10,
            epochs_value: 10,
            entropy: 0.0,
            normalize_advantages: false,
            reward_scale: 1.0,
            seed: 0,
            teacher: None,
            teacher_weight: 0.0,
            teacher_episodes: 0,
            teacher_min_uavs: 0,
            teacher_scope: Vec::new(),
            anchor_weight: 0.0,
            critic: Critic::Own,
            widths: Widths::PAPER,
            value_norm: false,
        }
    }
}

/// A PPO setting outside its allowed range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid PPO setting: `{field}` = {value}: {allowed}")]
pub struct PpoConfigError {
    /// The flag.
    pub field: &'static str,
    /// The value given.
    pub value: String,
    /// What is accepted.
    pub allowed: String,
}

impl PpoConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), PpoConfigError> {
        let err = |field, value: String, allowed: &str| {
            Err(PpoConfigError {
                field,
                value,
                allowed: allowed.to_owned(),
            })
        };
        // A number is shown as Rust reads it back (`1e300`, not three hundred digits; `NaN`).
        let bad_number =
            |field, value: f64, allowed: &str| err(field, format!("{value:?}"), allowed);
        if self.envs == 0 {
            return err("envs", self.envs.to_string(), "must be >= 1");
        }
        if !(0.0..=1.0).contains(&self.gamma) {
            return bad_number("gamma", self.gamma, "must be in [0, 1]");
        }
        if !(0.0..=1.0).contains(&self.gae_lambda) {
            return bad_number("gae_lambda", self.gae_lambda, "must be in [0, 1]");
        }
        if !(self.clip > 0.0 && self.clip < 1.0) {
            return bad_number("clip", self.clip, "must be in (0, 1)");
        }
        if !(self.lr_policy > 0.0 && self.lr_policy.is_finite()) {
            return bad_number("lr_policy", self.lr_policy, "must be > 0");
        }
        if !(self.lr_value > 0.0 && self.lr_value.is_finite()) {
            return bad_number("lr_value", self.lr_value, "must be > 0");
        }
        if self.minibatch == 0 {
            return err("minibatch", self.minibatch.to_string(), "must be >= 1");
        }
        if !(self.entropy >= 0.0 && self.entropy.is_finite()) {
            return bad_number("entropy", self.entropy, "must be >= 0");
        }
        if !(self.reward_scale > 0.0 && self.reward_scale.is_finite()) {
            return bad_number("reward_scale", self.reward_scale, "must be > 0");
        }
        if !(self.teacher_weight >= 0.0 && self.teacher_weight.is_finite()) {
            return bad_number(
                "teacher_weight",
                self.teacher_weight,
                "must be a finite number >= 0",
            );
        }
        if self.teacher_weight > 0.0 && self.teacher.is_none() {
            return err(
                "teacher",
                "none".into(),
                "must name a baseline when teacher_weight > 0",
            );
        }
        if let Some((field, value, allowed)) = self.widths.out_of_range() {
            return Err(PpoConfigError {
                field,
                value: value.to_string(),
                allowed,
            });
        }
        if self.teacher_min_uavs > 0 && self.teacher_weight == 0.0 {
            return err(
                "teacher_min_uavs",
                self.teacher_min_uavs.to_string(),
                "must be 0 without a teacher (teacher_weight > 0)",
            );
        }
        if let Some(scope) = self.teacher_scope.first() {
            if self.teacher_weight == 0.0 {
                return err(
                    "teacher_scope",
                    format!("{}={}..{}", scope.figure, scope.lo, scope.hi),
                    "must be empty without a teacher (teacher_weight > 0)",
                );
            }
        }
        for scope in &self.teacher_scope {
            if let Err(reason) = scope.sweep().and_then(|_| scope.ordered()) {
                return err(
                    "teacher_scope",
                    format!("{}={}..{}", scope.figure, scope.lo, scope.hi),
                    &reason,
                );
            }
        }
        if !(self.anchor_weight >= 0.0 && self.anchor_weight.is_finite()) {
            return bad_number(
                "anchor_weight",
                self.anchor_weight,
                "must be a finite number >= 0",
            );
        }
        if self.teacher_weight > 0.0 && self.teacher_episodes == 0 {
            return err(
                "teacher_episodes",
                self.teacher_episodes.to_string(),
                "must be >= 1 when teacher_weight > 0",
            );
        }
        Ok(())
    }

    /// Whether kickstarting applies to `mission` ([`PpoConfig::teacher_min_uavs`] and
    /// [`PpoConfig::teacher_scope`]); its weight is [`PpoConfig::teacher_weight_at`].
    pub fn kickstarts(&self, mission: &MissionConfig) -> bool {
        mission.uavs >= self.teacher_min_uavs
            && (self.teacher_scope.is_empty()
                || self.teacher_scope.iter().any(|s| s.contains(mission)))
    }

    /// The kickstarting weight of the update that starts after `episodes_done` PPO episodes:
    /// `teacher_weight * max(0, 1 - episodes_done / teacher_episodes)`, 0 without a teacher.
    pub fn teacher_weight_at(&self, episodes_done: u64) -> f64 {
        if self.teacher.is_none() || self.teacher_episodes == 0 {
            return 0.0;
        }
        let left = 1.0 - episodes_done as f64 / self.teacher_episodes as f64;
        self.teacher_weight * left.max(0.0)
    }
}

/// Why training could not start or go on.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// Bad mission configuration.
    #[error(transparent)]
    Mission(#[from] argus_core::ConfigError),
    /// Bad PPO settings.
    #[error(transparent)]
    Ppo(#[from] PpoConfigError),
    /// A varied parameter's range gives invalid missions.
    #[error("invalid --vary {figure}={lo}..{hi}: {reason}")]
    Vary {
        /// Its sweep key.
        figure: String,
        /// Its range.
        lo: u32,
        /// See `lo`.
        hi: u32,
        /// What is wrong.
        reason: String,
    },
    /// The network takes 4 x 21 x 21 crops.
    #[error("the network takes 21 x 21 crops; `crop` = {0}")]
    Crop(u32),
    /// A checkpoint could not be read or written.
    #[error("checkpoint {path}: {message}")]
    Checkpoint {
        /// The file.
        path: String,
        /// What went wrong.
        message: String,
    },
}

/// Figures of one update (one or more episodes).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct UpdateStats {
    /// Episodes finished so far.
    pub episodes: u64,
    /// Per-episode return averaged over UAVs, one value per episode of this update.
    pub returns: Vec<f64>,
    /// Mean clipped-surrogate loss over the policy minibatches.
    pub policy_loss: f64,
    /// Mean squared return error over the value minibatches.
    pub value_loss: f64,
    /// Mean approximate KL(old || new), `mean((r - 1) - ln r)`.
    pub approx_kl: f64,
    /// Fraction of samples whose ratio left `[1 - clip, 1 + clip]`.
    pub clip_fraction: f64,
    /// Mean policy entropy (nats).
    pub entropy: f64,
    /// Kickstarting weight of this update (0 without a teacher).
    #[serde(default)]
    pub teacher_weight: f64,
    /// Mean cross-entropy of the teacher's moves under the policy, over the policy
    /// minibatches (0 when the weight is 0).
    #[serde(default)]
    pub teacher_cross_entropy: f64,
    /// Anchoring weight of this update (0 where it is kickstarted or not anchored).
    #[serde(default)]
    pub anchor_weight: f64,
    /// Mean KL(anchor || policy) of the move probabilities, over the policy minibatches (0
    /// when the weight is 0).
    #[serde(default)]
    pub anchor_kl: f64,
    /// Environment transitions (UAV-steps) collected per second of this update.
    pub transitions_per_s: f64,
    /// Sample-gradients (both nets) per second of the optimisation phase.
    pub gradients_per_s: f64,
    /// The mission the update's episodes played (the first one's seed).
    pub mission: MissionConfig,
    /// Mean evaluation figures of the episodes collected: eta, sigma, beta.
    pub eta: f64,
    /// See `eta`.
    pub sigma: f64,
    /// See `eta`.
    pub beta: f64,
}

/// The trainer: both nets, their optimisers, the simulator and the trainer's stream.
pub struct Trainer {
    /// Base mission of every episode (its seed is the first episode's seed).
    pub mission: MissionConfig,
    /// Swept parameters drawn per update across their ranges (empty: every episode is
    /// `mission`); see [`scenarios::draw`].
    pub vary: Vec<Varied>,
    /// PPO settings.
    pub ppo: PpoConfig,
    /// The policy net (9 logits).
    pub policy: Net,
    /// The value net (1 output).
    pub value: Net,
    policy_opt: Adam,
    value_opt: Adam,
    rng: ChaCha8Rng,
    /// The value targets' running statistics (used under [`PpoConfig::value_norm`]).
    value_stats: ReturnStats,
    sim: VecMission,
    episodes_done: u64,
    buf: Rollout,
    teacher: Option<Box<dyn PolicyFactory + Send>>,
    /// The policy as PPO started, while [`PpoConfig::anchor_weight`] is above 0.
    anchor: Option<Net>,
}

/// Everything one update collects.
#[derive(Default)]
struct Rollout {
    obs: Observations,
    /// The value net's inputs when they are not `obs` (the team critic; empty otherwise).
    team: Vec<f32>,
    actions: Vec<u8>,
    logp: Vec<f32>,
    rewards: Vec<f32>,
    values: Vec<f32>,
    returns: Vec<f32>,
    advantages: Vec<f32>,
    /// The teacher's move in each state (kickstarting; empty without).
    labels: Vec<u8>,
    /// The kickstarting weight these labels carry (0, and no labels, without a teacher).
    teacher_weight: f64,
    /// The anchor's move probabilities in each state (anchoring; empty without).
    anchor_probs: Vec<f32>,
    /// The anchoring weight they carry (0, and no probabilities, without anchoring).
    anchor_weight: f64,
}

impl Rollout {
    /// Empties the buffer for an episode of `sim`'s missions, `steps` steps over `b` slots.
    fn start(&mut self, sim: &VecMission, steps: usize, b: usize, critic: Critic) {
        self.obs.start(sim, (steps + 1) * b);
        match critic {
            Critic::Own => self.team.clear(),
            Critic::Team => self.team.resize((steps + 1) * b * IN_LEN, 0.0),
        }
        self.actions.clear();
        self.logp.clear();
        self.labels.clear();
        self.teacher_weight = 0.0;
        self.anchor_probs.clear();
        self.anchor_weight = 0.0;
        self.rewards.resize(steps * b, 0.0);
    }

    /// Writes the observations of step `t` (`b` slots) from `sim`, with the team views when
    /// the buffer was started for the team critic.
    fn observe(&mut self, sim: &VecMission, t: usize, b: usize) {
        let at = t * b * IN_LEN..(t + 1) * b * IN_LEN;
        if !self.team.is_empty() {
            sim.observe_team(&mut self.team[at]);
        }
        self.obs.observe(sim, t * b);
    }

    /// Steps `sim` with `actions`, writing step `t`'s rewards and the observations of step
    /// `t + 1` (each mission's crops right after its step; with the team views when the
    /// buffer was started for the team critic).
    fn step(&mut self, sim: &mut VecMission, actions: &[Action], t: usize, b: usize) {
        let next = (t + 1) * b * IN_LEN..(t + 2) * b * IN_LEN;
        let rewards = &mut self.rewards[t * b..(t + 1) * b];
        self.obs.step(sim, actions, rewards, (t + 1) * b);
        if !self.team.is_empty() {
            sim.observe_team(&mut self.team[next]);
        }
    }

    /// What the value net reads: the team views, or the observations.
    fn value_inputs(&self) -> Inputs<'_> {
        if self.team.is_empty() {
            self.obs.inputs()
        } else {
            Inputs::Dense(&self.team)
        }
    }

    /// Once o_0..o_T and the rewards of `b` slots are in: V(o_t) for t = 0..=T (in chunks, to
    /// bound the workspace), then the advantages and value targets by [`gae`]. Under
    /// [`PpoConfig::value_norm`] the value net's outputs are mapped back to returns by `stats`
    /// first, and the targets are folded into `stats` and standardised by them.
    fn evaluate(
        &mut self,
        value: &Net,
        b: usize,
        ppo: &PpoConfig,
        stats: &mut ReturnStats,
        ws: &mut Workspace,
    ) {
        let steps = self.rewards.len() / b;
        let mut values = std::mem::take(&mut self.values);
        values.resize((steps + 1) * b, 0.0);
        let inputs = self.value_inputs();
        for (i, v) in values.chunks_mut(1024).enumerate() {
            value.forward_inputs(inputs.range(i * 1024, v.len()), v.len(), ws);
            v.copy_from_slice(ws.output());
        }
        if ppo.value_norm {
            stats.denormalise(&mut values);
        }
        self.values = values;
        gae(
            &self.rewards,
            &self.values,
            b,
            ppo,
            &mut self.advantages,
            &mut self.returns,
        );
        if ppo.value_norm {
            stats.update(&self.returns);
            stats.normalise(&mut self.returns);
        }
    }
}

/// One net's minibatch step, with scratch buffers of its own so the two nets can run in
/// parallel.
#[derive(Default)]
struct Learner {
    ws: Workspace,
    obs: Vec<f32>,
    d_out: Vec<f32>,
    probs: Vec<f32>,
}

impl Trainer {
    /// A fresh trainer whose episodes all play `mission`.
    pub fn new(mission: MissionConfig, ppo: PpoConfig) -> Result<Self, TrainError> {
        Self::with_ranges(mission, Vec::new(), ppo)
    }

    /// A fresh trainer whose updates each draw one of `vary`'s parameters across its range,
    /// the rest of `mission` unchanged (every episode of an update shares the draw).
    pub fn with_ranges(
        mission: MissionConfig,
        vary: Vec<Varied>,
        ppo: PpoConfig,
    ) -> Result<Self, TrainError> {
        mission.validate()?;
        ppo.validate()?;
        for v in &vary {
            v.validate(&mission).map_err(|reason| TrainError::Vary {
                figure: v.figure.clone(),
                lo: v.lo,
                hi: v.hi,
                reason,
            })?;
        }
        if mission.crop as usize * mission.crop as usize * 4 != IN_LEN {
            return Err(TrainError::Crop(mission.crop));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(ppo.seed);
        let policy = Net::init(ppo.widths, ACTIONS, &mut rng);
        let value = Net::init(ppo.widths, 1, &mut rng);
        let sim = VecMission::new(scenarios::draw(&mission, &vary, ppo.seed, 0), ppo.envs)?;
        Ok(Self {
            policy_opt: Adam::new(&policy, ppo.lr_policy as f32),
            value_opt: Adam::new(&value, ppo.lr_value as f32),
            mission,
            vary,
            ppo,
            policy,
            value,
            rng,
            value_stats: ReturnStats::default(),
            sim,
            episodes_done: 0,
            buf: Rollout::default(),
            teacher: None,
            anchor: None,
        })
    }

    /// The policy whose moves kickstarting pulls towards ([`PpoConfig::teacher`]); needed
    /// before the first update while [`PpoConfig::teacher_weight_at`] is above 0.
    pub fn set_teacher(&mut self, teacher: Box<dyn PolicyFactory + Send>) {
        self.teacher = Some(teacher);
    }

    /// The policy whose move probabilities anchoring keeps ([`PpoConfig::anchor_weight`]): the
    /// policy as PPO's first update found it (after a warm start or an imitation phase),
    /// carried by checkpoints; `None` without anchoring or before that update.
    pub fn anchor(&self) -> Option<&Net> {
        self.anchor.as_ref()
    }

    /// The value targets' running statistics (the default unless [`PpoConfig::value_norm`]).
    pub fn value_stats(&self) -> ReturnStats {
        self.value_stats
    }

    /// Episodes trained so far.
    pub fn episodes_done(&self) -> u64 {
        self.episodes_done
    }

    /// Whether the schedule is complete.
    pub fn is_done(&self) -> bool {
        self.episodes_done >= self.ppo.episodes
    }

    /// Collects `envs` episodes and optimises both nets on them (one pass of Algorithm 1's
    /// outer loop).
    pub fn update(&mut self) -> UpdateStats {
        let started = Instant::now();
        if self.ppo.anchor_weight > 0.0 && self.anchor.is_none() {
            self.anchor = Some(self.policy.clone());
        }
        self.collect();
        let collected = started.elapsed().as_secs_f64();
        let n = self.buf.actions.len();
        let mut stats = self.optimise();
        let optimised = started.elapsed().as_secs_f64() - collected;
        let m = self.sim.config().uavs as usize;
        let steps = self.sim.config().steps as usize;
        let envs = self.ppo.envs;
        // Per-episode return averaged over UAVs (rewards are [step][env][uav]).
        stats.returns = (0..envs)
            .map(|e| {
                let total: f64 = (0..steps)
                    .flat_map(|t| (0..m).map(move |i| (t * envs + e) * m + i))
                    .map(|k| f64::from(self.buf.rewards[k]))
                    .sum();
                total / m as f64
            })
            .collect();
        stats.mission = self.sim.config().clone();
        // Across ranges the next update gets a simulator of its own draw; on one mission the
        // same simulator goes on with the next seeds.
        let metrics = if self.vary.is_empty() {
            self.sim.reset()
        } else {
            let finished = self.sim.missions().iter().map(|m| m.metrics()).collect();
            self.sim = self.episodes_sim(self.episodes_done + envs as u64);
            finished
        };
        let summary = MetricsSummary::of(&metrics);
        stats.eta = summary.eta.mean;
        stats.sigma = summary.sigma.mean;
        stats.beta = summary.beta.mean;
        self.episodes_done += envs as u64;
        stats.episodes = self.episodes_done;
        stats.transitions_per_s = n as f64 / collected.max(1e-9);
        let grads = n as f64 * f64::from(self.ppo.epochs_policy + self.ppo.epochs_value);
        stats.gradients_per_s = grads / optimised.max(1e-9);
        stats
    }

    /// The simulator of the update that starts after `episodes_done` episodes.
    pub(crate) fn episodes_sim(&self, episodes_done: u64) -> VecMission {
        let config = scenarios::draw(&self.mission, &self.vary, self.ppo.seed, episodes_done);
        VecMission::new(config, self.ppo.envs).expect("the ranges were validated")
    }

    /// Rolls out the current policy for one whole episode in every slot.
    fn collect(&mut self) {
        let b = self.sim.agents();
        let steps = self.sim.config().steps as usize;
        let buf = &mut self.buf;
        buf.start(&self.sim, steps, b, self.ppo.critic);
        let weight = if self.ppo.kickstarts(self.sim.config()) {
            self.ppo.teacher_weight_at(self.episodes_done)
        } else {
            0.0
        };
        // Where kickstarting leaves an update out, anchoring keeps the move probabilities of
        // the policy as PPO started.
        let anchor = self.anchor.as_ref().filter(|_| weight == 0.0);
        if anchor.is_some() {
            buf.anchor_weight = self.ppo.anchor_weight;
        }
        let mut anchor_ws = Workspace::default();
        let mut teachers = if weight > 0.0 {
            let factory = self
                .teacher
                .as_deref()
                .expect("Trainer::set_teacher before training with a teacher weight");
            buf.teacher_weight = weight;
            teacher_policies(&self.sim, factory)
        } else {
            Vec::new()
        };
        let mut labels = vec![Action::STAY; b];
        let mut ws = Workspace::default();
        let mut probs = vec![0.0; b * ACTIONS];
        let mut actions = vec![Action::STAY; b];
        buf.observe(&self.sim, 0, b);
        for t in 0..steps {
            if !teachers.is_empty() {
                self.sim.act_with(&mut teachers, &mut labels);
                buf.labels.extend(labels.iter().map(|a| a.index() as u8));
            }
            let obs = buf.obs.inputs().range(t * b, b);
            if let Some(anchor) = anchor {
                anchor.forward_inputs(obs, b, &mut anchor_ws);
                softmax(anchor_ws.output(), ACTIONS, &mut probs);
                buf.anchor_probs.extend_from_slice(&probs);
            }
            self.policy.forward_inputs(obs, b, &mut ws);
            softmax(ws.output(), ACTIONS, &mut probs);
            for (i, p) in probs.chunks_exact(ACTIONS).enumerate() {
                actions[i] = ActionSelection::Sample.choose(p, &mut self.rng);
                let a = actions[i].index();
                buf.actions.push(a as u8);
                buf.logp.push(p[a].max(f32::MIN_POSITIVE).ln());
            }
            buf.step(&mut self.sim, &actions, t, b);
        }
        buf.evaluate(&self.value, b, &self.ppo, &mut self.value_stats, &mut ws);
        if self.ppo.normalize_advantages {
            let n = buf.advantages.len() as f32;
            let mean = buf.advantages.iter().sum::<f32>() / n;
            let var = buf
                .advantages
                .iter()
                .map(|a| (a - mean) * (a - mean))
                .sum::<f32>()
                / n;
            let sd = var.sqrt().max(1e-8);
            for a in &mut buf.advantages {
                *a = (*a - mean) / sd;
            }
        }
    }

    /// E_pi policy passes and E_V value passes over shuffled minibatches of the rollout.
    fn optimise(&mut self) -> UpdateStats {
        let n = self.buf.actions.len();
        let mb = self.ppo.minibatch;
        let mut order: Vec<usize> = (0..n).collect();
        let mut stats = UpdateStats::default();
        let (mut pol_batches, mut val_batches) = (0usize, 0usize);
        let mut pol = Learner::default();
        let mut val = Learner::default();
        let mut pol_grad = self.policy.zeros_like();
        let mut val_grad = self.value.zeros_like();
        let mut samples = 0usize;
        let epochs = self.ppo.epochs_policy.max(self.ppo.epochs_value);
        for epoch in 0..epochs {
            order.shuffle(&mut self.rng);
            for idx in order.chunks(mb) {
                let do_pol = epoch < self.ppo.epochs_policy;
                let do_val = epoch < self.ppo.epochs_value;
                let buf = &self.buf;
                let ppo = &self.ppo;
                let (policy, policy_opt) = (&mut self.policy, &mut self.policy_opt);
                let (value, value_opt) = (&mut self.value, &mut self.value_opt);
                let (p, v) = rayon::join(
                    || {
                        do_pol.then(|| {
                            pol.policy_step(policy, policy_opt, &mut pol_grad, buf, ppo, idx)
                        })
                    },
                    || do_val.then(|| val.value_step(value, value_opt, &mut val_grad, buf, idx)),
                );
                if let Some(p) = p {
                    stats.policy_loss += p.loss;
                    stats.approx_kl += p.kl;
                    stats.clip_fraction += p.clipped;
                    stats.entropy += p.entropy;
                    stats.teacher_cross_entropy += p.teacher_ce;
                    stats.anchor_kl += p.anchor_kl;
                    pol_batches += 1;
                    samples += idx.len();
                }
                if let Some(v) = v {
                    stats.value_loss += v;
                    val_batches += 1;
                }
            }
        }
        let pb = pol_batches.max(1) as f64;
        stats.policy_loss /= pb;
        stats.approx_kl /= pb;
        stats.clip_fraction /= samples.max(1) as f64;
        stats.entropy /= pb;
        stats.teacher_cross_entropy /= pb;
        stats.teacher_weight = self.buf.teacher_weight;
        stats.anchor_kl /= pb;
        stats.anchor_weight = self.buf.anchor_weight;
        stats.value_loss /= val_batches.max(1) as f64;
        stats
    }
}

/// Advantages and value targets of one rollout whose rewards are `[step][slot]` (`b` slots)
/// and whose values are `[step 0..=T][slot]`: `delta_t = s r_{t+1} + gamma V(o_{t+1}) - V(o_t)`,
/// `A_t = delta_t + gamma lambda A_{t+1}` with `V(o_T)` bootstrapping the time limit, and
/// `R_t = A_t + V(o_t)`. With lambda = 1 this is the paper's `R_t = r_{t+1} + gamma R_{t+1}`,
/// `R_T = V(o_T)`, `A_t = R_t - V(o_t)`.
fn gae(
    rewards: &[f32],
    values: &[f32],
    b: usize,
    ppo: &PpoConfig,
    advantages: &mut Vec<f32>,
    returns: &mut Vec<f32>,
) {
    let steps = rewards.len() / b;
    let gamma = ppo.gamma as f32;
    let gl = gamma * ppo.gae_lambda as f32;
    let scale = ppo.reward_scale as f32;
    advantages.resize(steps * b, 0.0);
    returns.resize(steps * b, 0.0);
    let mut next = vec![0.0f32; b];
    for t in (0..steps).rev() {
        for (i, a_next) in next.iter_mut().enumerate() {
            let k = t * b + i;
            let delta = scale * rewards[k] + gamma * values[k + b] - values[k];
            *a_next = delta + gl * *a_next;
            advantages[k] = *a_next;
            returns[k] = *a_next + values[k];
        }
    }
}

/// One sample's share of the policy loss.
#[derive(Clone, Copy, Debug)]
pub struct Surrogate {
    /// `-min(r A, clip(r) A) - c H`.
    pub loss: f32,
    /// pi(a|o) / pi_old(a|o).
    pub ratio: f32,
    /// H(pi(.|o)).
    pub entropy: f32,
}

/// The clipped surrogate of one sample, `-min(r A, clip(r, 1-e, 1+e) A) - c H`, and its
/// gradient with respect to the logits (written into `d_logits`), from the softmax `p`.
pub fn surrogate(
    p: &[f32],
    action: usize,
    advantage: f32,
    logp_old: f32,
    clip: f32,
    entropy_coef: f32,
    d_logits: &mut [f32],
) -> Surrogate {
    let ln = |q: f32| q.max(f32::MIN_POSITIVE).ln();
    let ratio = (ln(p[action]) - logp_old).exp();
    let surr1 = ratio * advantage;
    let surr2 = ratio.clamp(1.0 - clip, 1.0 + clip) * advantage;
    // d(-min)/d ln p_a: -r A where the unclipped term is the minimum, else 0.
    let g = if surr1 <= surr2 { -surr1 } else { 0.0 };
    let entropy = -p.iter().map(|&q| q * ln(q)).sum::<f32>();
    for (i, (d, &pi)) in d_logits.iter_mut().zip(p).enumerate() {
        let onehot = if i == action { 1.0 } else { 0.0 };
        // d ln p_a / d logit_i = 1[i = a] - p_i;  d(-c H)/d logit_i = c p_i (ln p_i + H).
        *d = g * (onehot - pi) + entropy_coef * pi * (ln(pi) + entropy);
    }
    Surrogate {
        loss: -surr1.min(surr2) - entropy_coef * entropy,
        ratio,
        entropy,
    }
}

/// Figures of one policy minibatch.
struct PolicyStep {
    loss: f64,
    kl: f64,
    /// Clipped samples (a count; normalised by the caller).
    clipped: f64,
    entropy: f64,
    /// Mean cross-entropy of the teacher's moves (0 without labels).
    teacher_ce: f64,
    /// Mean KL(anchor || policy) (0 without the anchor's probabilities).
    anchor_kl: f64,
}

/// One policy per UAV of every slot of `sim`, from `factory` (sample `e * M + i`).
pub(crate) fn teacher_policies(
    sim: &VecMission,
    factory: &dyn PolicyFactory,
) -> Vec<Box<dyn Policy>> {
    let m = sim.config().uavs as usize;
    sim.missions()
        .iter()
        .flat_map(|mission| (0..m as u16).map(|i| factory.build(mission.config(), i)))
        .collect()
}

/// Adds `scale` times the gradient of `-ln p[action]` with respect to the logits,
/// `p_i - 1[i = action]`, to `d_logits`; returns `-ln p[action]`.
pub(crate) fn add_cross_entropy(p: &[f32], action: usize, scale: f32, d_logits: &mut [f32]) -> f32 {
    for (i, (d, &pi)) in d_logits.iter_mut().zip(p).enumerate() {
        *d += scale * (pi - f32::from(u8::from(i == action)));
    }
    -p[action].max(f32::MIN_POSITIVE).ln()
}

/// Adds `scale` times the gradient of KL(q || p) with respect to the logits of `p`,
/// `p_i - q_i`, to `d_logits`; returns KL(q || p).
pub(crate) fn add_kl_to(p: &[f32], q: &[f32], scale: f32, d_logits: &mut [f32]) -> f32 {
    let mut kl = 0.0;
    for ((d, &pi), &qi) in d_logits.iter_mut().zip(p).zip(q) {
        *d += scale * (pi - qi);
        if qi > 0.0 {
            kl += qi * (qi.ln() - pi.max(f32::MIN_POSITIVE).ln());
        }
    }
    kl
}

impl Learner {
    /// Writes the floats of the samples `idx` of `inputs` (a rollout's observations or
    /// value inputs).
    fn gather(&mut self, inputs: Inputs, idx: &[usize]) {
        self.obs.resize(idx.len() * IN_LEN, 0.0);
        for (dst, &k) in self.obs.chunks_exact_mut(IN_LEN).zip(idx) {
            inputs.copy_sample(k, dst);
        }
    }

    /// Clipped surrogate: L = -mean(min(r A, clip(r, 1-e, 1+e) A)) - c H.
    fn policy_step(
        &mut self,
        net: &mut Net,
        opt: &mut Adam,
        grad: &mut Net,
        buf: &Rollout,
        ppo: &PpoConfig,
        idx: &[usize],
    ) -> PolicyStep {
        self.gather(buf.obs.inputs(), idx);
        let n = idx.len();
        net.forward(&self.obs, n, &mut self.ws);
        self.probs.resize(n * ACTIONS, 0.0);
        softmax(self.ws.output(), ACTIONS, &mut self.probs);
        self.d_out.resize(n * ACTIONS, 0.0);
        let clip = ppo.clip as f32;
        let (lo, hi) = (1.0 - clip, 1.0 + clip);
        let inv = 1.0 / n as f32;
        let mut s = PolicyStep {
            loss: 0.0,
            kl: 0.0,
            clipped: 0.0,
            entropy: 0.0,
            teacher_ce: 0.0,
            anchor_kl: 0.0,
        };
        // Above 0 only for a rollout that the teacher labelled, or the anchor
        // (`Trainer::collect`).
        let w = buf.teacher_weight as f32;
        let wa = buf.anchor_weight as f32;
        for (j, &k) in idx.iter().enumerate() {
            let p = &self.probs[j * ACTIONS..(j + 1) * ACTIONS];
            let d = &mut self.d_out[j * ACTIONS..(j + 1) * ACTIONS];
            let o = surrogate(
                p,
                buf.actions[k] as usize,
                buf.advantages[k],
                buf.logp[k],
                clip,
                ppo.entropy as f32,
                d,
            );
            if w > 0.0 {
                let ce = add_cross_entropy(p, buf.labels[k] as usize, w, d);
                s.teacher_ce += f64::from(ce);
            }
            if wa > 0.0 {
                let q = &buf.anchor_probs[k * ACTIONS..(k + 1) * ACTIONS];
                s.anchor_kl += f64::from(add_kl_to(p, q, wa, d));
            }
            for di in d.iter_mut() {
                *di *= inv;
            }
            s.loss += f64::from(o.loss);
            s.kl += f64::from((o.ratio - 1.0) - o.ratio.ln());
            s.clipped += f64::from(u8::from(o.ratio < lo || o.ratio > hi));
            s.entropy += f64::from(o.entropy);
        }
        grad.fill_zero();
        net.backward(&self.obs, &self.d_out, &mut self.ws, grad);
        opt.step(net, grad);
        let nf = n as f64;
        PolicyStep {
            loss: s.loss / nf,
            kl: s.kl / nf,
            clipped: s.clipped,
            entropy: s.entropy / nf,
            teacher_ce: s.teacher_ce / nf,
            anchor_kl: s.anchor_kl / nf,
        }
    }

    /// Value loss mean (R - V)^2; returns it.
    fn value_step(
        &mut self,
        net: &mut Net,
        opt: &mut Adam,
        grad: &mut Net,
        buf: &Rollout,
        idx: &[usize],
    ) -> f64 {
        self.gather(buf.value_inputs(), idx);
        let n = idx.len();
        net.forward(&self.obs, n, &mut self.ws);
        self.d_out.resize(n, 0.0);
        let mut loss = 0.0;
        for (j, &k) in idx.iter().enumerate() {
            let err = self.ws.output()[j] - buf.returns[k];
            loss += f64::from(err * err);
            self.d_out[j] = 2.0 * err / n as f32;
        }
        grad.fill_zero();
        net.backward(&self.obs, &self.d_out, &mut self.ws, grad);
        opt.step(net, grad);
        loss / n as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn loss_at(logits: &[f32], a: usize, adv: f32, logp_old: f32, c: f32) -> f32 {
        let mut p = vec![0.0; ACTIONS];
        softmax(logits, ACTIONS, &mut p);
        let mut d = vec![0.0; ACTIONS];
        surrogate(&p, a, adv, logp_old, 0.1, c, &mut d).loss
    }

    #[test]
    fn rejected_numbers_are_shown_as_written() {
        // Each bad value names its field and is printed as Rust reads it back: not three
        // hundred digits for 1e300, `NaN` as such, and a whole float with its `.0`.
        let cases = [
            (
                PpoConfig {
                    lr_policy: f64::INFINITY,
                    ..PpoConfig::default()
                },
                "`lr_policy` = inf: must be > 0",
            ),
            (
                PpoConfig {
                    gamma: 1e300,
                    ..PpoConfig::default()
                },
                "`gamma` = 1e300: must be in [0, 1]",
            ),
            (
                PpoConfig {
                    clip: f64::NAN,
                    ..PpoConfig::default()
                },
                "`clip` = NaN: must be in (0, 1)",
            ),
            (
                PpoConfig {
                    gae_lambda: 2.0,
                    ..PpoConfig::default()
                },
                "`gae_lambda` = 2.0: must be in [0, 1]",
            ),
            (
                PpoConfig {
                    entropy: -0.5,
                    ..PpoConfig::default()
                },
                "`entropy` = -0.5: must be >= 0",
            ),
        ];
        for (ppo, shown) in cases {
            let e = ppo.validate().expect_err(shown);
            assert_eq!(e.to_string(), format!("invalid PPO setting: {shown}"));
        }
    }

    #[test]
    fn gae_with_lambda_one_is_the_bootstrapped_return_and_zero_is_one_step() {
        // Two slots, three steps; values for steps 0..=3.
        let rewards = [1.0, -2.0, 0.5, 3.0, 2.0, 0.0];
        let values = [0.3, 0.1, -0.4, 0.9, 1.5, -1.0, 2.0, 0.25];
        let (mut adv, mut ret) = (Vec::new(), Vec::new());
        let mut ppo = PpoConfig {
            gamma: 0.9,
            ..PpoConfig::default()
        };
        gae(&rewards, &values, 2, &ppo, &mut adv, &mut ret);
        for i in 0..2 {
            let mut r = values[6 + i];
            for t in (0..3).rev() {
                r = rewards[t * 2 + i] + 0.9 * r;
                assert!((ret[t * 2 + i] - r).abs() < 1e-5, "R[{t}][{i}]");
                assert!((adv[t * 2 + i] - (r - values[t * 2 + i])).abs() < 1e-5);
            }
        }
        ppo.gae_lambda = 0.0;
        gae(&rewards, &values, 2, &ppo, &mut adv, &mut ret);
        for k in 0..6 {
            let td = rewards[k] + 0.9 * values[k + 2] - values[k];
            assert!((adv[k] - td).abs() < 1e-6, "A[{k}]");
        }
    }

    #[test]
    fn surrogate_gradient_matches_finite_differences() {
        let logits = [0.3, -0.2, 0.5, 0.1, 0.0, -0.4, 0.2, 0.05, -0.1];
        let mut p = vec![0.0; ACTIONS];
        softmax(&logits, ACTIONS, &mut p);
        // Inside the clip range (ratio near 1), and clipped on each side.
        for (logp_old, adv, c) in [
            (p[2].ln() + 0.02, 1.5f32, 0.0f32),
            (p[2].ln() + 0.02, -0.7, 0.01),
            (p[2].ln() - 0.5, 2.0, 0.0),
            (p[2].ln() + 0.5, -2.0, 0.0),
        ] {
            let mut d = vec![0.0; ACTIONS];
            surrogate(&p, 2, adv, logp_old, 0.1, c, &mut d);
            for i in 0..ACTIONS {
                let h = 1e-3;
                let mut up = logits;
                up[i] += h;
                let mut down = logits;
                down[i] -= h;
                let num = (loss_at(&up, 2, adv, logp_old, c) - loss_at(&down, 2, adv, logp_old, c))
                    / (2.0 * h);
                assert!(
                    (num - d[i]).abs() < 2e-3,
                    "logit {i}: numeric {num} analytic {}",
                    d[i]
                );
            }
        }
        // Clipped with a positive advantage above 1 + eps: no gradient.
        let mut d = vec![0.0; ACTIONS];
        surrogate(&p, 2, 2.0, p[2].ln() - 0.5, 0.1, 0.0, &mut d);
        assert!(d.iter().all(|&x| x == 0.0));
    }
}
