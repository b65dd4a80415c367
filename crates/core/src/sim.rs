//! The in-process simulator: one [`World`] and one [`Agent`] per UAV wired together in the
//! step order of docs/model.md §2, their maps exchanged directly (`Knowledge::merge_peer`),
//! and a vectorized form that steps many episodes at once (rayon across episodes) into one
//! observation buffer.

use crate::agent::Agent;
use crate::config::{ConfigError, MissionConfig, RewardWeights, TrackingCredit};
use crate::geometry::{Action, Cell, Footprint};
use crate::maps::PreMerge;
use crate::metrics::EpisodeMetrics;
use crate::policy::{Policy, PolicyFactory};
use crate::reward::{self, RewardTerms};
use crate::rng::episode_seed;
use crate::world::World;
use rayon::prelude::*;
use std::sync::Arc;

/// One episode in one process.
#[derive(Clone, Debug)]
pub struct Mission {
    config: Arc<MissionConfig>,
    world: World,
    agents: Vec<Agent>,
    exchange: Exchange,
    order: Vec<usize>,
    rewards: Vec<RewardTerms>,
    agent_beta: Vec<f64>,
    /// Per target, the UAVs near it at this step (empty with the paper's l_r1).
    watchers: Vec<Watchers>,
    global_beta: f64,
    eta: f64,
}

impl Mission {
    /// Resets a mission (docs/model.md §2, t = 0: place, sense, merge).
    pub fn new(config: MissionConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        let config = Arc::new(config);
        let footprint = Arc::new(Footprint::of(&config));
        let m = config.uavs as usize;
        let agents: Vec<Agent> = (0..m)
            .map(|i| Agent::new(config.clone(), footprint.clone(), i as u16))
            .collect();
        let mut mission = Self {
            world: World::new(config.clone(), footprint),
            exchange: Exchange::new(&agents),
            agents,
            order: (0..m).collect(),
            rewards: vec![RewardTerms::default(); m],
            agent_beta: vec![0.0; m],
            watchers: Vec::new(),
            global_beta: 0.0,
            eta: 0.0,
            config,
        };
        mission.sense_and_merge(false);
        Ok(mission)
    }

    /// Steps the UAVs in this order (a permutation of `0..M`) instead of by id. The outcome
    /// must not depend on it; tests use it to check exactly that.
    pub fn set_order(&mut self, order: Vec<usize>) {
        let mut sorted = order.clone();
        sorted.sort_unstable();
        assert!(
            sorted.iter().copied().eq(0..self.agents.len()),
            "order must be a permutation"
        );
        self.order = order;
    }

    /// The configuration.
    pub fn config(&self) -> &MissionConfig {
        &self.config
    }

    /// The world (truth).
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The agents, by id.
    pub fn agents(&self) -> &[Agent] {
        &self.agents
    }

    /// Whether all T steps have run.
    pub fn is_done(&self) -> bool {
        self.world.is_done()
    }

    /// Each UAV's reward terms for the last step (credited to its last action).
    pub fn rewards(&self) -> &[RewardTerms] {
        &self.rewards
    }

    /// docs/model.md §2 steps 4 (agents' side) and 5: every agent takes its sensing; then
    /// every agent merges, from each peer whose link holds, the peer's maps as they stood
    /// before this step's merges.
    /// With `stamped`, the agents' FOVs were stamped with the world's
    /// ([`World::advance_stamping`]) and the agents take in the rest of their sensing.
    fn sense_and_merge(&mut self, stamped: bool) {
        for &i in &self.order {
            let world = &self.world;
            if stamped {
                self.agents[i].sense_stamped(|s| world.sensing(i, s));
            } else {
                self.agents[i].sense_with(|s| world.sensing(i, s));
            }
        }
        self.exchange
            .run(&mut self.agents, &self.order, &self.world);
    }

    /// Runs one step (docs/model.md §2, steps 2-7 for the given actions); rewards are then in
    /// [`Self::rewards`].
    pub fn step(&mut self, actions: &[Action]) {
        // Each UAV's FOV goes into the world's map and its agent's in one pass.
        let agents = &mut self.agents;
        self.world
            .advance_stamping(actions, |i, map, footprint, cell, t| {
                agents[i].stamp_fov_also(map, footprint, cell, t);
            });
        self.sense_and_merge(true);
        self.score();
    }

    fn score(&mut self) {
        let cfg = &*self.config;
        let t = self.world.step();
        let cells = cfg.cells();
        let d_s = cfg.sensing_range;
        let eta = self.world.running_eta();
        let global_beta = self.world.running_beta();
        let global_tracking = eta - self.eta;
        let global_exploration =
            reward::exploration(cells, cfg.uavs, d_s, global_beta, self.global_beta);
        let uav_cells = self.world.uav_cells();
        let target_cells = self.world.target_cells();
        let reach2 = d_s * d_s;
        // Per target: the UAVs within d_s, the nearest one's squared distance and how many
        // are that near.
        let credit = cfg.reward.tracking_credit;
        let watchers = &mut self.watchers;
        watchers.clear();
        if credit != TrackingCredit::Each {
            watchers.extend(target_cells.iter().map(|t| {
                let mut w = Watchers {
                    within: 0,
                    nearest2: i64::MAX,
                    nearest: 0,
                };
                for d2 in uav_cells.iter().map(|u| u.dist2(*t)) {
                    w.within += u32::from((d2 as f64) < reach2);
                    if d2 < w.nearest2 {
                        (w.nearest2, w.nearest) = (d2, 1);
                    } else if d2 == w.nearest2 {
                        w.nearest += 1;
                    }
                }
                w
            }));
        }
        for i in 0..self.agents.len() {
            let me = uav_cells[i];
            fn near(
                me: Cell,
                cs: &[Cell],
                skip: Option<usize>,
                reach2: f64,
            ) -> impl Iterator<Item = f64> + '_ {
                cs.iter()
                    .enumerate()
                    .filter(move |&(j, c)| Some(j) != skip && (me.dist2(*c) as f64) < reach2)
                    .map(move |(_, c)| me.dist(*c))
            }
            let k = self.agents[i].knowledge();
            let beta = reward::exploration_rate(k.cells().step_sum(), t, cells);
            self.rewards[i] = RewardTerms {
                local_tracking: reward::local_tracking(
                    d_s,
                    target_cells.iter().enumerate().filter_map(|(j, c)| {
                        let d2 = me.dist2(*c);
                        if (d2 as f64) >= reach2 {
                            return None;
                        }
                        let w = match credit {
                            TrackingCredit::Each => 1,
                            TrackingCredit::Shared => watchers[j].within,
                            TrackingCredit::Nearest if d2 == watchers[j].nearest2 => {
                                watchers[j].nearest
                            }
                            TrackingCredit::Nearest => return None,
                        };
                        Some((me.dist(*c), w))
                    }),
                ),
                global_tracking,
                history_tracking: k.target_value_sum_clipped(t, cfg.target_decay),
                local_exploration: reward::exploration(
                    cells,
                    cfg.uavs,
                    d_s,
                    beta,
                    self.agent_beta[i],
                ),
                global_exploration,
                proximity: reward::proximity(d_s, near(me, uav_cells, Some(i), reach2)),
                boundary: reward::boundary(self.world.rejected()[i]),
            };
            self.agent_beta[i] = beta;
        }
        self.eta = eta;
        self.global_beta = global_beta;
    }

    /// Asks every UAV's policy for its next action (`policies[i]` drives UAV `i`).
    pub fn act(&mut self, policies: &mut [Box<dyn Policy>], actions: &mut [Action]) {
        for &i in &self.order {
            actions[i] = self.agents[i].act(policies[i].as_mut());
        }
    }

    /// Writes every UAV's o_t into `out` (`M` samples of `4 * crop * crop`, by id).
    pub fn observe(&self, out: &mut [f32]) {
        let n = 4 * (self.config.crop * self.config.crop) as usize;
        for (agent, o) in self.agents.iter().zip(out.chunks_exact_mut(n)) {
            agent.observe(o);
        }
    }

    /// Writes every UAV's compact observation into `out` (`M` samples of
    /// `compact::compact_len(crop)`, by id).
    pub fn observe_compact(&self, out: &mut [u16]) {
        let n = crate::compact::compact_len(self.config.crop);
        for (agent, o) in self.agents.iter().zip(out.chunks_exact_mut(n)) {
            agent.observe_compact(o);
        }
    }

    /// Writes every UAV's team view into `out` (`M` samples of `4 * crop * crop`, by id):
    /// the centralised critic's input ([`World::write_team_views`]).
    pub fn observe_team(&self, out: &mut [f32]) {
        self.world.write_team_views(self.config.crop as usize, out);
    }

    /// The metrics so far (final once [`Self::is_done`]).
    pub fn metrics(&self) -> EpisodeMetrics {
        self.world.metrics()
    }

    /// Runs a whole episode with one policy per UAV from `factory`; returns its metrics and,
    /// per step `0..=T`, the UAV cells.
    pub fn run(config: MissionConfig, factory: &dyn PolicyFactory) -> Result<Episode, ConfigError> {
        let mut mission = Mission::new(config)?;
        let m = mission.agents.len();
        let mut policies: Vec<_> = (0..m as u16)
            .map(|i| factory.build(&mission.config, i))
            .collect();
        let mut actions = vec![Action::STAY; m];
        let mut tracks = Vec::with_capacity(mission.config.steps as usize + 1);
        tracks.push(mission.world.uav_cells().to_vec());
        let mut returns = RewardTerms::default();
        while !mission.is_done() {
            mission.act(&mut policies, &mut actions);
            mission.step(&actions);
            tracks.push(mission.world.uav_cells().to_vec());
            for r in &mission.rewards {
                returns.add_scaled(r, 1.0 / m as f64);
            }
        }
        Ok(Episode {
            metrics: mission.metrics(),
            tracks,
            returns,
        })
    }
}

/// The in-process map exchange (docs/model.md §3.5): the peers' maps are at hand, so a
/// receiver merges from each peer directly what changed since its last merge from it, with no
/// mirror and no delta. The distributed runtime exchanges deltas through the
/// [`Relay`](crate::relay::Relay) instead; both equal the full-map merge.
#[derive(Clone, Debug)]
struct Exchange {
    /// Per agent: its tiles and rows as they stood before this step's merges.
    saved: Vec<PreMerge>,
    /// `merged[receiver * M + sender]`: the sender's version the receiver last merged.
    merged: Vec<u32>,
    /// Per agent: its version after this step's sensing.
    versions: Vec<u32>,
}

impl Exchange {
    fn new(agents: &[Agent]) -> Self {
        let m = agents.len();
        Self {
            saved: agents.iter().map(|a| a.knowledge().pre_merge()).collect(),
            merged: vec![0; m * m],
            versions: vec![0; m],
        }
    }

    /// One step's merges, after every agent's sensing, over the links that hold.
    fn run(&mut self, agents: &mut [Agent], order: &[usize], world: &World) {
        let m = agents.len();
        for (v, a) in self.versions.iter_mut().zip(agents.iter()) {
            *v = a.knowledge().version();
        }
        for &r in order {
            for &s in order {
                if world.link(r, s) {
                    let [receiver, peer] = agents
                        .get_disjoint_mut([r, s])
                        .expect("a UAV does not merge from itself");
                    let [saved, peer_saved] = self
                        .saved
                        .get_disjoint_mut([r, s])
                        .expect("a UAV does not merge from itself");
                    let k = r * m + s;
                    receiver.merge_peer(saved, peer, peer_saved, self.merged[k]);
                    self.merged[k] = self.merged[k].max(self.versions[s]);
                }
            }
        }
    }
}

/// The UAVs near one target at one step, for l_r1's credit (docs/model.md §6).
#[derive(Clone, Copy, Debug)]
struct Watchers {
    /// UAVs within d_s.
    within: u32,
    /// The nearest UAV's squared distance.
    nearest2: i64,
    /// UAVs at that distance.
    nearest: u32,
}

/// The outcome of one episode.
#[derive(Clone, Debug, PartialEq)]
pub struct Episode {
    /// eta, sigma, beta.
    pub metrics: EpisodeMetrics,
    /// `tracks[t][i]`: UAV `i`'s cell at step `t`.
    pub tracks: Vec<Vec<Cell>>,
    /// Each reward term summed over the episode's steps, averaged over the UAVs (unweighted;
    /// `returns.total(&config.reward)` is the mean per-UAV return, undiscounted).
    pub returns: RewardTerms,
}

/// Runs `episodes` episodes (seeds `config.seed + i`) in parallel and returns their metrics
/// in episode order.
pub fn evaluate(
    config: &MissionConfig,
    factory: &dyn PolicyFactory,
    episodes: usize,
) -> Result<Vec<EpisodeMetrics>, ConfigError> {
    evaluate_with(config, factory, episodes, |e| e.metrics)
}

/// [`evaluate`], keeping what `keep` takes of each [`Episode`].
pub fn evaluate_with<T: Send>(
    config: &MissionConfig,
    factory: &dyn PolicyFactory,
    episodes: usize,
    keep: impl Fn(Episode) -> T + Sync,
) -> Result<Vec<T>, ConfigError> {
    config.validate()?;
    (0..episodes as u64)
        .into_par_iter()
        .map(|i| {
            let cfg = MissionConfig {
                seed: episode_seed(config.seed, i),
                ..config.clone()
            };
            Mission::run(cfg, factory).map(&keep)
        })
        .collect()
}

/// Many episodes stepped together, for training and throughput. Sample `e * M + i` of every
/// buffer is UAV `i` of episode slot `e`.
pub struct VecMission {
    config: MissionConfig,
    missions: Vec<Mission>,
    next_episode: u64,
}

impl VecMission {
    /// `envs` episodes with seeds `config.seed + 0..envs`.
    pub fn new(config: MissionConfig, envs: usize) -> Result<Self, ConfigError> {
        config.validate()?;
        let mut v = Self {
            config,
            missions: Vec::with_capacity(envs),
            next_episode: 0,
        };
        v.missions = (0..envs)
            .map(|_| v.next_mission())
            .collect::<Result<_, _>>()?;
        Ok(v)
    }

    fn next_mission(&mut self) -> Result<Mission, ConfigError> {
        let seed = episode_seed(self.config.seed, self.next_episode);
        self.next_episode += 1;
        Mission::new(MissionConfig {
            seed,
            ..self.config.clone()
        })
    }

    /// The mission every slot plays (the first episode's seed).
    pub fn config(&self) -> &MissionConfig {
        &self.config
    }

    /// Number of episode slots.
    pub fn envs(&self) -> usize {
        self.missions.len()
    }

    /// Samples per step: envs * M.
    pub fn agents(&self) -> usize {
        self.missions.len() * self.config.uavs as usize
    }

    /// Floats per observation sample.
    pub fn obs_len(&self) -> usize {
        4 * (self.config.crop * self.config.crop) as usize
    }

    /// The episodes.
    pub fn missions(&self) -> &[Mission] {
        &self.missions
    }

    /// Steps every episode with `actions` (one per sample) and writes each sample's total
    /// reward into `rewards`.
    pub fn step(&mut self, actions: &[Action], rewards: &mut [f32]) {
        let m = self.config.uavs as usize;
        let w = self.config.reward;
        self.missions
            .par_iter_mut()
            .zip(actions.par_chunks(m))
            .zip(rewards.par_chunks_mut(m))
            .for_each(|((mission, a), r)| step_one(mission, a, r, &w));
    }

    /// [`Self::step`], then [`Self::observe`] into `out`, mission by mission: each mission's
    /// crops are written right after its step, while its maps are still in cache. The same
    /// rewards and observations as the two calls.
    pub fn step_observe(&mut self, actions: &[Action], rewards: &mut [f32], out: &mut [f32]) {
        let n = self.obs_len();
        self.step_then(actions, rewards, out, n, Mission::observe);
    }

    /// [`Self::step_observe`] with the observations in their compact form
    /// (`agents() * compact::compact_len(crop)` values).
    pub fn step_observe_compact(
        &mut self,
        actions: &[Action],
        rewards: &mut [f32],
        out: &mut [u16],
    ) {
        let n = crate::compact::compact_len(self.config.crop);
        self.step_then(actions, rewards, out, n, Mission::observe_compact);
    }

    /// Steps each mission and then has `observe` write its `per_agent` values per UAV into
    /// its share of `out`.
    fn step_then<T: Send>(
        &mut self,
        actions: &[Action],
        rewards: &mut [f32],
        out: &mut [T],
        per_agent: usize,
        observe: impl Fn(&Mission, &mut [T]) + Sync,
    ) {
        let m = self.config.uavs as usize;
        let w = self.config.reward;
        self.missions
            .par_iter_mut()
            .zip(actions.par_chunks(m))
            .zip(rewards.par_chunks_mut(m))
            .zip(out.par_chunks_mut(per_agent * m))
            .for_each(|(((mission, a), r), o)| {
                step_one(mission, a, r, &w);
                observe(mission, o);
            });
    }

    /// Asks each UAV's own policy (`policies[e * M + i]`) for its next action, without
    /// stepping: [`Self::step`] then plays these actions or others (imitation labels the
    /// states a student visits with a teacher's moves).
    pub fn act_with(&mut self, policies: &mut [Box<dyn Policy>], actions: &mut [Action]) {
        let m = self.config.uavs as usize;
        self.missions
            .par_iter_mut()
            .zip(policies.par_chunks_mut(m))
            .zip(actions.par_chunks_mut(m))
            .for_each(|((mission, p), a)| mission.act(p, a));
    }

    /// Writes every sample's observation into `out` (`agents() * obs_len()` floats).
    pub fn observe(&self, out: &mut [f32]) {
        let n = self.obs_len() * self.config.uavs as usize;
        self.missions
            .par_iter()
            .zip(out.par_chunks_mut(n))
            .for_each(|(mission, o)| mission.observe(o));
    }

    /// Writes every sample's compact observation into `out` (`agents() *
    /// compact::compact_len(crop)` values).
    pub fn observe_compact(&self, out: &mut [u16]) {
        let n = crate::compact::compact_len(self.config.crop) * self.config.uavs as usize;
        self.missions
            .par_iter()
            .zip(out.par_chunks_mut(n))
            .for_each(|(mission, o)| mission.observe_compact(o));
    }

    /// Writes every sample's team view into `out` (`agents() * obs_len()` floats), as
    /// [`Mission::observe_team`].
    pub fn observe_team(&self, out: &mut [f32]) {
        let n = self.obs_len() * self.config.uavs as usize;
        self.missions
            .par_iter()
            .zip(out.par_chunks_mut(n))
            .for_each(|(mission, o)| mission.observe_team(o));
    }

    /// Whether the current episodes have ended (all share T).
    pub fn is_done(&self) -> bool {
        self.missions.iter().all(Mission::is_done)
    }

    /// Replaces every episode with the next seeds; returns the finished episodes' metrics.
    pub fn reset(&mut self) -> Vec<EpisodeMetrics> {
        let finished = self.missions.iter().map(Mission::metrics).collect();
        for i in 0..self.missions.len() {
            self.missions[i] = self.next_mission().expect("config was validated");
        }
        finished
    }
}

/// Steps `mission` with `actions` and writes each UAV's total reward under `weights`.
fn step_one(
    mission: &mut Mission,
    actions: &[Action],
    rewards: &mut [f32],
    weights: &RewardWeights,
) {
    mission.step(actions);
    for (r, terms) in rewards.iter_mut().zip(mission.rewards()) {
        *r = terms.total(weights) as f32;
    }
}
