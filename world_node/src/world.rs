//! `world_node`: the mission's clock and truth over DDS. It publishes the mission, waits for
//! every node to join, then runs [`argus_runtime::drive`] with DDS as the link, publishes the
//! metrics every step and writes the report.

use anyhow::{bail, Context as _, Result};
use argus_args::ScenarioArgs;
use argus_msgs::std_types::{
    Float64MultiArray, MarkerArray, OccupancyGrid, PoseStamped, RosType, TFMessage, Time,
};
use argus_msgs::{
    InboxMsg, MapTilesMsg, MissionMetricsMsg, MissionSpecMsg, SensingMsg, TargetStatesMsg,
    UavActionMsg,
};
use argus_record::Recorder;
use argus_ros::dds::{self, names, qos, NetworkArgs};
use argus_ros::viz::{self, Trails};
use argus_ros::{Node, Publisher, Subscription};
use argus_runtime::{drive_observed, Incoming, MissionReport, Pace, WorldLink, WorldRuntime};
use clap::Parser;
use futures::stream::{self, LocalBoxStream, SelectAll, StreamExt};
use serde::de::DeserializeOwned;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use tokio_util::task::AbortOnDropHandle;

/// Options of `world_node`.
#[derive(Parser, Debug)]
#[command(
    name = "world_node",
    about = "The world of an Argus mission: clock, truth, radio and score."
)]
pub struct WorldArgs {
    /// The mission.
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// The mission's name and the master key.
    #[command(flatten)]
    pub creds: argus_ros::mission::CredentialArgs,
    /// Make a fresh key folder for this mission (its name, its number of UAVs) at DIR and
    /// exit: DIR/world.key (the master key, for this node), DIR/target_sim.key and
    /// DIR/uav_N.key. Refuses to overwrite keys.
    #[arg(long, value_name = "DIR")]
    pub write_keys: Option<PathBuf>,
    /// Id tagging every message of this mission (default: drawn from the clock).
    #[arg(long)]
    pub mission_id: Option<u64>,
    /// Lockstep: the longest a phase waits for the UAVs, in milliseconds. A UAV that misses it
    /// stays in place, is counted, and is not waited for until it is heard from again.
    #[arg(long, default_value_t = 2000, value_parser = clap::value_parser!(u64).range(1..=600_000))]
    pub deadline_ms: u64,
    /// Real-time mode: one step every 1/RATE seconds instead of lockstep (RATE in
    /// [0.001, 10000]).
    #[arg(long, value_name = "RATE")]
    pub rate_hz: Option<f64>,
    /// How long to wait for target_sim_node and every uav_node to join (match every topic),
    /// in seconds; the first step then waits as long again for every UAV's first answer.
    #[arg(long, default_value_t = 60, value_parser = clap::value_parser!(u64).range(1..=86_400))]
    pub join_timeout_s: u64,
    /// Write the report (metrics, counters, tracks, relay record) as JSON here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Publish the visualization topics (`/world/markers`, `/uav_N/pose`, and each UAV's
    /// `/uav_N/map`) every this many steps; 0: none. They never hold up the lockstep.
    #[arg(long, default_value_t = 1)]
    pub viz_every: u32,
    /// Log the step and running eta every this many steps (`progress step=N`); 0: never.
    #[arg(long, default_value_t = 50)]
    pub progress_every: u32,
    /// Record every topic of the mission (CDR with the `.msg` schemas) into this MCAP file.
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// Network interfaces.
    #[command(flatten)]
    pub net: NetworkArgs,
    /// Check the options (the mission, the pace, the report and recording paths) and exit,
    /// without starting the mission.
    #[arg(long)]
    pub check: bool,
}

impl WorldArgs {
    fn pace(&self) -> Result<Pace> {
        match self.rate_hz {
            None => Ok(Pace::Lockstep {
                deadline: Duration::from_millis(self.deadline_ms),
            }),
            Some(r) if (0.001..=10_000.0).contains(&r) => Ok(Pace::RealTime {
                period: Duration::from_secs_f64(1.0 / r),
            }),
            Some(r) => bail!("--rate-hz = {r}: must be in [0.001, 10000]"),
        }
    }
}

/// How a world_node run ended.
#[derive(Debug)]
pub enum WorldOutcome {
    /// The mission ran all its steps.
    Completed(MissionReport),
    /// Stopped by a signal before the end (the partial report was still written).
    Interrupted(MissionReport),
    /// `--check`: the options are valid.
    Checked,
    /// `--write-keys`: the key folder was written.
    KeysWritten,
}

/// Runs `world_node` with `args`.
pub fn run(args: WorldArgs) -> Result<WorldOutcome> {
    let started = Instant::now();
    let config = args.scenario.load()?;
    let pace = args.pace()?;
    let mission_id = args.mission_id.unwrap_or_else(argus_ros::mission::fresh_id);
    let uavs = config.uavs as u16;
    let name = args.creds.mission.clone();
    if let Some(dir) = &args.write_keys {
        argus_auth::write_key_folder(dir, &name, uavs).context("--write-keys")?;
        return Ok(WorldOutcome::KeysWritten);
    }
    let keys = argus_auth::MissionKeys::derive(&args.creds.key()?, &name, uavs)?;
    dds::runtime()?.block_on(async {
        if args.check {
            if let Some(path) = &args.report {
                check_writable(path)?;
            }
            if let Some(path) = &args.record {
                check_writable(path)?;
            }
            return Ok(WorldOutcome::Checked);
        }
        let mut recorder = args.record.as_deref().map(Recorder::create).transpose()?;
        let spec = MissionSpecMsg::new(mission_id, &keys, &config, args.viz_every);
        if let Some(r) = &mut recorder {
            r.record(names::MISSION, &spec, Time::now().nanos())?;
        }
        let mut runtime = WorldRuntime::new(config, mission_id)?
            .with_external_targets()
            .with_keys(keys);
        // An unwritable report path fails now, not after the whole mission.
        if let Some(path) = &args.report {
            write_report(&runtime.report(), path)?;
        }
        // The mission as read-only parameters (`ros2 param dump /world_node`).
        let mut parameters = dds::config_parameters(runtime.config());
        parameters.extend([
            ("mission".to_owned(), dds::ParameterValue::String(name.clone())),
            ("mission_id".to_owned(), dds::ParameterValue::String(format!("{mission_id:016x}"))),
            ("rate_hz".to_owned(), dds::ParameterValue::Double(args.rate_hz.unwrap_or(0.0))),
            ("deadline_ms".to_owned(), dds::ParameterValue::Integer(args.deadline_ms as i64)),
            ("viz_every".to_owned(), dds::ParameterValue::Integer(i64::from(args.viz_every))),
        ]);
        let mut step_us = Vec::new();
        let mut checkpoint = Checkpoint::new(args.report.as_deref());
        let mut rebuilds = 0;
        // The first step waits as long for every UAV's first answer: a matched endpoint may be
        // another mission's node (one namespace and domain), an answer only this mission's.
        let join = Duration::from_secs(args.join_timeout_s);
        let outcome = loop {
            // A participant, its endpoints and the mission, and the mission driven over them
            // until it ends or the participant's threads do (then all of it is built again
            // and the mission goes on from the step it was at).
            let context = dds::context(&args.net)?;
            let watchdog = dds::DdsWatchdog::start();
            let (mut node, spinner) = dds::node(&context, "/", "world_node", &parameters)?;
            let world = Endpoints::new(&mut node, uavs, recorder.is_some())?;
            world
                .spec
                .publish(spec.clone())
                .map_err(|e| anyhow::anyhow!("cannot publish the mission: {e:?}"))?;
            let _respec = if argus_ros::KEEPS_LATE_JOINER_HISTORY {
                None
            } else {
                let again = dds::publisher::<MissionSpecMsg>(&mut node, names::MISSION, &qos::latched())?;
                let spec = spec.clone();
                Some(AbortOnDropHandle::new(tokio::spawn(async move {
                    loop {
                        tokio::time::sleep(Duration::from_secs(1)).await;
                        let _ = again.publish(spec.clone());
                    }
                })))
            };
            if rebuilds == 0 {
                tracing::info!(
                    mission = %name,
                    mission_id,
                    uavs,
                    steps = runtime.config().steps,
                    "mission published"
                );
                tokio::select! {
                    r = world.wait_for_peers(&node, join) => r?,
                    _ = watchdog.lost() => return Err(watchdog.error()),
                }
                tracing::info!(
                    join_s = (started.elapsed().as_secs_f64() * 100.0).round() / 100.0,
                    "every topic matched; the mission starts (its first step waits for every UAV's answer)"
                );
            } else {
                // The nodes that are alive find the new participant within a few seconds;
                // the dead ones are the protocol's business (absent, counted).
                let wait = Duration::from_secs(args.join_timeout_s.min(REJOIN_WAIT_S));
                if let Err(e) = world.wait_for_peers(&node, wait).await {
                    tracing::warn!("going on without every node: {e:#}");
                }
                tracing::info!(
                    step = runtime.step(),
                    "the mission goes on over a new participant"
                );
            }
            let mut link = DdsLink {
                mission: format!("mission={name} id={mission_id:016x}"),
                endpoints: &world,
                events: world.events(),
                viz_every: args.viz_every,
                trails: Trails::default(),
                recorder: recorder.take(),
                flushed: Instant::now(),
            };
            let outcome = tokio::select! {
                r = drive_observed(&mut runtime, &mut link, pace, join, |w, us| {
                    step_us.push(us);
                    let step = w.step();
                    if args.progress_every > 0 && step.is_multiple_of(args.progress_every) {
                        tracing::info!(step, eta = %format!("{:.4}", w.metrics_msg().eta), "progress");
                    }
                    checkpoint.maybe_write(w, &step_us);
                }) => Some(r.map_err(anyhow::Error::from)),
                _ = watchdog.lost() => {
                    recorder = link.recorder.take();
                    drop(link);
                    drop(world);
                    rebuilds += 1;
                    if rebuilds > MAX_REBUILDS {
                        break Some(Err(watchdog.error()));
                    }
                    tracing::warn!(
                        step = runtime.step(),
                        "{}; building the participant again",
                        dds::DdsLost
                    );
                    // Its threads are gone: nothing to leave cleanly. Those still winding
                    // down must end before the next watchdog counts, or it sees them end.
                    drop((node, spinner, context));
                    if !dds::DdsWatchdog::wait_until_none(Duration::from_secs(5)).await {
                        tracing::warn!("the old participant's DDS threads still run after 5 s");
                    }
                    continue;
                }
                _ = dds::shutdown_signal() => None,
            };
            if let Some(Ok(_)) = outcome {
                // Let the last inboxes reach the UAVs before the participant goes.
                tokio::time::sleep(Duration::from_millis(300)).await;
            }
            recorder = link.recorder.take();
            drop(link);
            drop(world);
            dds::close(node, spinner, context).await;
            break outcome;
        };
        let mut report = runtime.report();
        report.step_us = step_us;
        if let Some(path) = &args.report {
            write_report(&report, path)?;
        }
        if let Some(r) = recorder.take() {
            let n = r.finish()?;
            tracing::info!(messages = n, "recording written");
        }
        match outcome {
            Some(Ok(_)) => Ok(WorldOutcome::Completed(report)),
            Some(Err(e)) => Err(e),
            None => Ok(WorldOutcome::Interrupted(report)),
        }
    })
}

/// How long a rebuilt participant waits for the other nodes to match it, at most, in seconds.
const REJOIN_WAIT_S: u64 = 10;

/// How often the world builds its participant again before it gives up.
const MAX_REBUILDS: u32 = 20;

/// Whether a file can be written at `path` (created and removed again if it did not exist).
fn check_writable(path: &std::path::Path) -> Result<()> {
    let existed = path.exists();
    std::fs::OpenOptions::new()
        .append(true)
        .create(true)
        .open(path)
        .with_context(|| format!("cannot write {}", path.display()))?;
    if !existed {
        let _ = std::fs::remove_file(path);
    }
    Ok(())
}

/// Writes `report` as JSON to `path` atomically (a temporary file renamed over it), so that
/// a crash leaves the previous whole report, never half of one.
fn write_report(report: &MissionReport, path: &std::path::Path) -> Result<()> {
    let json = serde_json::to_string(report).context("cannot serialize the report")?;
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, json).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))
}

/// The report written as the mission goes: at most every [`Checkpoint::EVERY`], marked
/// incomplete, its metrics over the steps run; a crashed world leaves the last one.
struct Checkpoint<'a> {
    path: Option<&'a std::path::Path>,
    last: Instant,
}

impl<'a> Checkpoint<'a> {
    const EVERY: Duration = Duration::from_millis(500);

    fn new(path: Option<&'a std::path::Path>) -> Self {
        Self {
            path,
            last: Instant::now(),
        }
    }

    fn maybe_write(&mut self, world: &WorldRuntime, step_us: &[u64]) {
        let Some(path) = self.path else { return };
        if self.last.elapsed() < Self::EVERY {
            return;
        }
        let mut report = world.report();
        report.step_us = step_us.to_vec();
        if let Err(e) = write_report(&report, path) {
            tracing::warn!("cannot checkpoint the report: {e:#}");
        }
        self.last = Instant::now();
    }
}

/// The world's publishers and subscriptions.
struct Endpoints {
    spec: Publisher<MissionSpecMsg>,
    metrics: Publisher<MissionMetricsMsg>,
    score: Publisher<Float64MultiArray>,
    sensing: Vec<Publisher<SensingMsg>>,
    inbox: Vec<Publisher<InboxMsg>>,
    tiles: Vec<Subscription<MapTilesMsg>>,
    actions: Vec<Subscription<UavActionMsg>>,
    targets: Subscription<TargetStatesMsg>,
    markers: Publisher<MarkerArray>,
    tf: Publisher<TFMessage>,
    poses: Vec<Publisher<PoseStamped>>,
    /// The UAVs' recency maps, subscribed only to be recorded.
    maps: Vec<Subscription<OccupancyGrid>>,
}

impl Endpoints {
    fn new(node: &mut Node, uavs: u16, recording: bool) -> Result<Self> {
        let step = qos::per_step();
        let mut this = Self {
            spec: dds::publisher::<MissionSpecMsg>(node, names::MISSION, &qos::latched())?,
            metrics: dds::publisher::<MissionMetricsMsg>(node, names::METRICS, &qos::metrics())?,
            score: dds::publisher::<Float64MultiArray>(node, names::SCORE, &qos::metrics())?,
            targets: dds::subscription::<TargetStatesMsg>(
                node,
                names::TARGET_STATES,
                &qos::target_states(),
            )?,
            markers: dds::publisher::<MarkerArray>(node, names::MARKERS, &qos::viz())?,
            tf: dds::publisher::<TFMessage>(node, names::TF, &qos::viz())?,
            sensing: Vec::new(),
            inbox: Vec::new(),
            tiles: Vec::new(),
            actions: Vec::new(),
            poses: Vec::new(),
            maps: Vec::new(),
        };
        for i in 0..uavs {
            this.sensing.push(dds::publisher::<SensingMsg>(
                node,
                &names::sensing(i),
                &step,
            )?);
            this.inbox
                .push(dds::publisher::<InboxMsg>(node, &names::inbox(i), &step)?);
            this.tiles.push(dds::subscription::<MapTilesMsg>(
                node,
                &names::map_tiles(i),
                &step,
            )?);
            this.actions.push(dds::subscription::<UavActionMsg>(
                node,
                &names::action(i),
                &step,
            )?);
            this.poses.push(dds::publisher::<PoseStamped>(
                node,
                &names::pose(i),
                &qos::viz(),
            )?);
            if recording {
                this.maps.push(dds::subscription::<OccupancyGrid>(
                    node,
                    &names::map(i),
                    &qos::viz(),
                )?);
            }
        }
        Ok(this)
    }

    /// The nodes not matched yet on every topic: `uav_node N` and `target_sim_node`.
    fn missing(&self, node: &Node) -> Vec<String> {
        let mut missing: Vec<String> = (0..self.sensing.len())
            .filter(|&i| {
                self.sensing[i].get_subscription_count(node) == 0
                    || self.inbox[i].get_subscription_count(node) == 0
                    || self.tiles[i].get_publisher_count(node) == 0
                    || self.actions[i].get_publisher_count(node) == 0
            })
            .map(|i| format!("uav_node {i} ({})", names::uav_ns(i as u16)))
            .collect();
        if self.targets.get_publisher_count(node) == 0 {
            missing.push("target_sim_node".to_owned());
        }
        missing
    }

    async fn wait_for_peers(&self, node: &Node, timeout: Duration) -> Result<()> {
        let until = Instant::now() + timeout;
        loop {
            let missing = self.missing(node);
            if missing.is_empty() {
                return Ok(());
            }
            if Instant::now() >= until {
                bail!(
                    "did not join within {} s: {}",
                    timeout.as_secs(),
                    missing.join(", ")
                );
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    /// Every incoming message, as one stream. A message on one UAV's topic that names another
    /// UAV, and a sample that cannot be decoded, are rejected here.
    fn events(&self) -> SelectAll<LocalBoxStream<'_, Event>> {
        let mut all: Vec<LocalBoxStream<'_, Event>> = Vec::new();
        all.extend(per_uav(
            &self.tiles,
            names::map_tiles,
            "from_uav",
            |m| m.from_uav,
            Incoming::Tiles,
        ));
        all.extend(per_uav(
            &self.actions,
            names::action,
            "uav",
            |m| m.uav,
            Incoming::Action,
        ));
        all.push(
            self.targets
                .async_stream()
                .map(|r| match r {
                    Ok((m, _)) => Incoming::Targets(m).into(),
                    Err(e) => Incoming::Rejected(format!("{}: {e:?}", names::TARGET_STATES)).into(),
                })
                .boxed_local(),
        );
        for (i, sub) in self.maps.iter().enumerate() {
            all.push(
                sub.async_stream()
                    .filter_map(
                        move |r| async move { r.ok().map(|(m, _)| Event::Map(i as u16, m)) },
                    )
                    .boxed_local(),
            );
        }
        stream::select_all(all)
    }
}

/// What arrives at the world: the protocol's messages, and UAV maps (only recorded).
enum Event {
    Protocol(Incoming),
    Map(u16, OccupancyGrid),
}

impl From<Incoming> for Event {
    fn from(m: Incoming) -> Self {
        Event::Protocol(m)
    }
}

/// One stream per UAV topic of `subs` (UAV `i` on `topic(i)`): a message whose `field`
/// (`sender`) names another UAV, and a sample that cannot be decoded, are rejected.
fn per_uav<'a, M: DeserializeOwned + 'static>(
    subs: &'a [Subscription<M>],
    topic: fn(u16) -> String,
    field: &'static str,
    sender: fn(&M) -> u16,
    wrap: fn(M) -> Incoming,
) -> impl Iterator<Item = LocalBoxStream<'a, Event>> + 'a {
    subs.iter().enumerate().map(move |(i, sub)| {
        let topic = topic(i as u16);
        sub.async_stream()
            .map(move |r| match r {
                Ok((m, _)) if usize::from(sender(&m)) == i => wrap(m).into(),
                Ok((m, _)) => {
                    Incoming::Rejected(format!("{field} {} on {topic}", sender(&m))).into()
                }
                Err(e) => Incoming::Rejected(format!("{topic}: {e:?}")).into(),
            })
            .boxed_local()
    })
}

/// [`WorldLink`] over the world's DDS endpoints, with visualization and recording.
struct DdsLink<'a> {
    /// The label naming the mission in `/world/score`.
    mission: String,
    endpoints: &'a Endpoints,
    events: SelectAll<LocalBoxStream<'a, Event>>,
    viz_every: u32,
    trails: Trails,
    recorder: Option<Recorder>,
    /// When the recording was last written out (every [`Checkpoint::EVERY`]).
    flushed: Instant,
}

impl DdsLink<'_> {
    /// Records `msg` when recording; the topic name is only built then.
    fn record<T: RosType + serde::Serialize, S: AsRef<str>>(
        &mut self,
        topic: impl FnOnce() -> S,
        msg: &T,
    ) {
        if let Some(r) = &mut self.recorder {
            if let Err(e) = r.record(topic().as_ref(), msg, Time::now().nanos()) {
                tracing::warn!("recording stopped: {e:#}");
                self.recorder = None;
            }
        }
    }
}

fn publish<M: serde::Serialize + std::fmt::Debug>(p: &Publisher<M>, m: M, what: &str) {
    if let Err(e) = p.publish(m) {
        tracing::warn!("cannot publish {what}: {e:?}");
    }
}

impl WorldLink for DdsLink<'_> {
    fn send_sensing(&mut self, msg: SensingMsg) {
        let i = msg.uav;
        self.record(|| names::sensing(i), &msg);
        publish(&self.endpoints.sensing[i as usize], msg, "sensing");
    }

    fn send_inbox(&mut self, msg: InboxMsg) {
        let i = msg.uav;
        self.record(|| names::inbox(i), &msg);
        publish(&self.endpoints.inbox[i as usize], msg, "inbox");
    }

    fn send_metrics(&mut self, msg: MissionMetricsMsg) {
        let score = Float64MultiArray::of_mission(
            &self.mission,
            &["step", "eta", "sigma", "beta"],
            vec![f64::from(msg.step), msg.eta, msg.sigma, msg.beta],
        );
        self.record(|| names::SCORE, &score);
        self.record(|| names::METRICS, &msg);
        publish(&self.endpoints.score, score, "score");
        publish(&self.endpoints.metrics, msg, "metrics");
    }

    fn observe(&mut self, world: &WorldRuntime) {
        if self.flushed.elapsed() >= Checkpoint::EVERY {
            if let Some(r) = &mut self.recorder {
                if let Err(e) = r.flush() {
                    tracing::warn!("recording stopped: {e:#}");
                    self.recorder = None;
                }
            }
            self.flushed = Instant::now();
        }
        if self.viz_every == 0 {
            return;
        }
        let truth = world.world();
        self.trails.push(truth.uav_cells());
        if !truth.step().is_multiple_of(self.viz_every) {
            return;
        }
        let stamp = Time::now();
        let markers = viz::markers(truth, &self.trails, stamp);
        self.record(|| names::MARKERS, &markers);
        publish(&self.endpoints.markers, markers, "markers");
        let tf = viz::transforms(truth.uav_cells(), stamp);
        self.record(|| names::TF, &tf);
        publish(&self.endpoints.tf, tf, "tf");
        for (i, &c) in truth.uav_cells().iter().enumerate() {
            let pose = viz::pose(c, stamp);
            self.record(|| names::pose(i as u16), &pose);
            publish(&self.endpoints.poses[i], pose, "pose");
        }
    }

    async fn recv(&mut self, until: Instant) -> Option<Incoming> {
        loop {
            let event = tokio::time::timeout_at(until.into(), self.events.next())
                .await
                .ok()
                .flatten()?;
            match event {
                Event::Map(i, m) => self.record(|| names::map(i), &m),
                Event::Protocol(m) => {
                    match &m {
                        Incoming::Tiles(t) => self.record(|| names::map_tiles(t.from_uav), t),
                        Incoming::Action(a) => self.record(|| names::action(a.uav), a),
                        Incoming::Targets(s) => self.record(|| names::TARGET_STATES, s),
                        Incoming::Rejected(_) => {}
                    }
                    return Some(m);
                }
            }
        }
    }
}
