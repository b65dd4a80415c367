//! DDS plumbing shared by the nodes: the participant (domain from `ROS_DOMAIN_ID`, the
//! interfaces chosen explicitly), the node, the topics and their QoS, logging and signals.

use crate::{Context, Node, Publisher, Subscription};
use anyhow::{bail, Context as _, Result};
use argus_msgs::std_types::RosType;
use clap::Args;
#[cfg(not(feature = "zenoh"))]
use ros2_client::dds::rustdds::{DomainParticipantBuilder, Topic};
pub use ros2_client::parameters::ParameterValue;
use ros2_client::qos::{Durability, History};
#[cfg(feature = "zenoh")]
use ros2_client::zenoh::Topic;
use ros2_client::{MessageTypeName, Name, NodeName, NodeOptions, QosProfile};
use std::net::{IpAddr, Ipv4Addr};

/// The highest domain id ROS 2 accepts on Linux.
pub const MAX_DOMAIN_ID: u16 = 232;

/// Which network interfaces DDS uses.
#[derive(Args, Debug, Clone, Default)]
pub struct NetworkArgs {
    /// Address of an interface DDS may use for discovery and data (repeatable), for missions
    /// across hosts. Default: loopback only (127.0.0.1).
    #[arg(long = "interface", value_name = "IP")]
    pub interfaces: Vec<IpAddr>,
}

impl NetworkArgs {
    /// The interface addresses to use.
    pub fn addresses(&self) -> Vec<IpAddr> {
        if self.interfaces.is_empty() {
            vec![IpAddr::V4(Ipv4Addr::LOCALHOST)]
        } else {
            self.interfaces.clone()
        }
    }
}

/// The domain id from `ROS_DOMAIN_ID` (unset or empty: 0).
pub fn domain_id() -> Result<u16> {
    domain_id_from(std::env::var("ROS_DOMAIN_ID").ok().as_deref())
}

fn domain_id_from(value: Option<&str>) -> Result<u16> {
    match value.map(str::trim) {
        None | Some("") => Ok(0),
        Some(v) => match v.parse::<u16>() {
            Ok(d) if d <= MAX_DOMAIN_ID => Ok(d),
            _ => bail!("ROS_DOMAIN_ID = {v:?}: must be an integer in 0..={MAX_DOMAIN_ID}"),
        },
    }
}

/// A ROS 2 context on the chosen interfaces and the `ROS_DOMAIN_ID` domain.
///
/// RustDDS 0.15 ends its event-loop and discovery threads on any poll error, EINTR included,
/// and a signal handler that runs on one of them makes its poll return EINTR. So the signals
/// the nodes handle (SIGINT, SIGTERM) are blocked while the participant starts its threads,
/// which inherit the mask, and unblocked again on the calling thread, where they are then
/// delivered. A stop and continue (SIGSTOP/SIGCONT) still interrupts those polls: see
/// [`DdsWatchdog`].
#[cfg(not(feature = "zenoh"))]
pub fn context(net: &NetworkArgs) -> Result<Context> {
    let domain = domain_id()?;
    let participant = with_handled_signals_blocked(|| {
        DomainParticipantBuilder::new(domain)
            .with_only_networks(net.addresses())
            .build()
    })
    .with_context(|| format!("cannot create a DDS participant in domain {domain}"))?;
    Context::from_domain_participant(participant).context("cannot create a ROS 2 context")
}

/// A ROS 2 context over a Zenoh session in the `ROS_DOMAIN_ID` domain. The session's
/// configuration comes from the environment as with `rmw_zenoh` (`ZENOH_SESSION_CONFIG_URI`,
/// `ZENOH_CONFIG_OVERRIDE`); `launch_scripts/mission.sh --transport zenoh` makes the world
/// node a router on `--interface` (or 127.0.0.1) and every other node its client.
#[cfg(feature = "zenoh")]
pub fn context(net: &NetworkArgs) -> Result<Context> {
    let _ = net;
    let domain = domain_id()?;
    let options = ros2_client::zenoh::ContextOptions::new().domain_id(domain);
    with_handled_signals_blocked(|| Context::with_options(options))
        .map_err(|e| anyhow::anyhow!("{e:?}"))
        .with_context(|| format!("cannot open a Zenoh session in domain {domain}"))
}

/// Runs `f` with SIGINT, SIGTERM and SIGCONT blocked on this thread (threads it starts keep
/// them blocked), then restores the mask.
fn with_handled_signals_blocked<T>(f: impl FnOnce() -> T) -> T {
    // SAFETY: plain sigset manipulation on local values and this thread's mask.
    unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        let mut old: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGCONT] {
            libc::sigaddset(&mut set, sig);
        }
        libc::pthread_sigmask(libc::SIG_BLOCK, &set, &mut old);
        let out = f();
        libc::pthread_sigmask(libc::SIG_SETMASK, &old, std::ptr::null_mut());
        out
    }
}

/// Exit status of a node whose DDS threads ended (see [`DdsWatchdog`]): EX_TEMPFAIL, "run me
/// again". `launch_scripts/mission.sh` restarts such a node into the running mission.
pub const EXIT_DDS_LOST: u8 = 75;

/// Watches this process's RustDDS threads ("RustDDS Participant N event loop" and "RustDDS
/// discovery thread"). They end when a poll is interrupted (after SIGSTOP/SIGCONT: a Ctrl-Z, a
/// debugger attach, a paused VM), and a participant without them neither sends nor receives
/// and is dropped by its peers when its lease runs out. A node that sees them gone exits with
/// [`EXIT_DDS_LOST`] (crash-only: its restart rejoins the mission).
pub struct DdsWatchdog {
    threads: usize,
}

impl DdsWatchdog {
    /// Counts the RustDDS threads running now (after the participant started).
    pub fn start() -> Self {
        Self {
            threads: rustdds_threads(),
        }
    }

    /// Resolves once fewer RustDDS threads run than at [`DdsWatchdog::start`].
    pub async fn lost(&self) {
        if self.threads == 0 {
            return std::future::pending().await;
        }
        loop {
            tokio::time::sleep(std::time::Duration::from_millis(20)).await;
            if rustdds_threads() < self.threads {
                return;
            }
        }
    }

    /// The error a node exits with when [`DdsWatchdog::lost`] resolved.
    pub fn error(&self) -> anyhow::Error {
        DdsLost.into()
    }

    /// Waits, up to `limit`, until no RustDDS thread of this process runs: after a dropped
    /// participant, so that a watchdog started for the next one does not count the old one's
    /// threads, which end a while after the drop (and would then look like the new one's
    /// lost). Whether they all ended.
    pub async fn wait_until_none(limit: std::time::Duration) -> bool {
        let start = std::time::Instant::now();
        while rustdds_threads() > 0 {
            if start.elapsed() >= limit {
                return false;
            }
            tokio::time::sleep(std::time::Duration::from_millis(20)).await;
        }
        true
    }
}

/// A node's DDS threads ended: the error behind [`EXIT_DDS_LOST`].
#[derive(Debug, Clone, Copy, thiserror::Error)]
#[error(
    "the DDS threads of this process ended (RustDDS 0.15 stops them when a poll is \
     interrupted, e.g. after SIGSTOP/SIGCONT)"
)]
pub struct DdsLost;

/// The exit status for a node's error: [`EXIT_DDS_LOST`] when its DDS threads ended (the
/// launch script then starts the node again), else 1.
pub fn exit_status(e: &anyhow::Error) -> std::process::ExitCode {
    if e.chain().any(|c| c.is::<DdsLost>()) {
        std::process::ExitCode::from(EXIT_DDS_LOST)
    } else {
        std::process::ExitCode::FAILURE
    }
}

/// How many threads of this process bear a RustDDS name (`/proc/self/task/*/comm`).
fn rustdds_threads() -> usize {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
        return 0;
    };
    tasks
        .filter_map(|t| std::fs::read_to_string(t.ok()?.path().join("comm")).ok())
        .filter(|name| name.starts_with("RustDDS"))
        .count()
}

/// A node's spinner task (graph events, parameter services).
pub struct Spinner(tokio::task::JoinHandle<()>);

/// A node `namespace/name` with its spinner running on the current tokio runtime, the
/// process's logs on its `/rosout` ([`crate::rosout`]) and `parameters` declared read-only
/// (`ros2 param dump` shows them; setting one is refused). `use_sim_time` is ros2-client's
/// own: it may be set, and changes nothing in a mission, whose clock is its step.
pub fn node(
    context: &Context,
    namespace: &str,
    name: &str,
    parameters: &[(String, ParameterValue)],
) -> Result<(Node, Spinner)> {
    let node_name = NodeName::new(namespace, name)
        .with_context(|| format!("bad node name {namespace}/{name}"))?;
    let frozen = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let check = frozen.clone();
    // The Zenoh backend's own rosout logger cannot be shared; the node makes one below.
    let mut options = NodeOptions::new()
        .enable_rosout(cfg!(not(feature = "zenoh")))
        .parameter_validator(Box::new(move |name, _| {
            if check.load(std::sync::atomic::Ordering::SeqCst) {
                Err(format!(
                    "parameter {name} is read-only: it describes the running mission"
                ))
            } else {
                Ok(())
            }
        }));
    for (k, v) in parameters {
        options = options.declare_parameter(k, v.clone());
    }
    #[allow(unused_mut)]
    let mut node = context
        .new_node(node_name, options)
        .map_err(|e| anyhow::anyhow!("{e:?}"))
        .with_context(|| format!("cannot create node {namespace}/{name}"))?;
    frozen.store(true, std::sync::atomic::Ordering::SeqCst);
    #[cfg(not(feature = "zenoh"))]
    let task = {
        crate::rosout::attach(node.logging_handle());
        let spinner = node.spinner().context("cannot create the node's spinner")?;
        tokio::spawn(async move {
            if let Err(e) = spinner.spin().await {
                tracing::warn!("spinner stopped: {e:?}");
            }
        })
    };
    // Zenoh: the parameter services run on the session's own tasks; nothing to spin.
    #[cfg(feature = "zenoh")]
    let task = {
        let logger = node
            .create_logger()
            .map_err(|e| anyhow::anyhow!("{e:?}"))
            .context("cannot create the node's rosout logger")?;
        crate::rosout::attach(logger);
        tokio::spawn(async {})
    };
    Ok((node, Spinner(task)))
}

/// The longest [`close`] waits for the DDS participant to shut down.
pub const CLOSE_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(5);

/// Leaves the ROS 2 graph cleanly, so that peers forget this node at once: the node (after
/// its publishers and subscriptions, which the caller has dropped), then its spinner, then
/// the participant. So that no node hangs at its exit, the participant shuts down on a thread
/// of its own, waited for at most [`CLOSE_TIMEOUT`]: RustDDS 0.15 joins its discovery and
/// event-loop threads there, and the discovery thread blocks while its queue to the event loop
/// is full. Past the timeout the node goes on (and exits); its peers forget it when its lease
/// runs out.
pub async fn close(node: Node, spinner: Spinner, context: Context) {
    crate::rosout::detach();
    drop(node);
    let _ = tokio::time::timeout(std::time::Duration::from_secs(1), spinner.0).await;
    let (done, closed) = tokio::sync::oneshot::channel::<()>();
    let teardown = std::thread::Builder::new()
        .name("argus-dds-close".to_owned())
        .spawn(move || {
            drop(context);
            let _ = done.send(());
        });
    if teardown.is_ok() && tokio::time::timeout(CLOSE_TIMEOUT, closed).await.is_err() {
        tracing::warn!(
            "the DDS participant did not shut down within {} s; leaving it to the process's exit",
            CLOSE_TIMEOUT.as_secs()
        );
    }
}

/// A mission configuration as parameters: every field of the scenario file under its key
/// (`reward.local_tracking` for nested ones); integers beyond `i64` as strings.
pub fn config_parameters(config: &argus_core::MissionConfig) -> Vec<(String, ParameterValue)> {
    fn flatten(prefix: &str, v: &serde_json::Value, out: &mut Vec<(String, ParameterValue)>) {
        use serde_json::Value;
        let value = match v {
            Value::Object(map) => {
                for (k, v) in map {
                    let key = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    flatten(&key, v, out);
                }
                return;
            }
            Value::Bool(b) => ParameterValue::Boolean(*b),
            Value::Number(n) => match (n.as_i64(), n.as_f64()) {
                (Some(i), _) => ParameterValue::Integer(i),
                (None, Some(f)) if !n.is_u64() => ParameterValue::Double(f),
                _ => ParameterValue::String(n.to_string()),
            },
            Value::String(s) => ParameterValue::String(s.clone()),
            other => ParameterValue::String(other.to_string()),
        };
        out.push((prefix.to_owned(), value));
    }
    let mut out = Vec::new();
    let json = serde_json::to_value(config).expect("a MissionConfig is plain data");
    flatten("", &json, &mut out);
    out
}

/// The QoS of each topic.
pub mod qos {
    use super::*;

    /// Per-step protocol messages (sensing, inbox, tiles, actions): best-effort, volatile.
    /// What is lost is recovered by the protocol itself: the world asks again for what it
    /// has not received, and every answer is idempotent (`argus_runtime`'s resend). Reliable
    /// delivery would hold every later sample behind a lost one until the writer's next
    /// heartbeat (10% loss made steps 580x slower). The depth covers a burst of steps.
    pub fn per_step() -> QosProfile {
        QosProfile::publisher_default()
            .reliability_best_effort()
            .history(History::KeepLast { depth: 32 })
    }

    /// The mission spec: reliable, transient-local, the latest one.
    pub fn latched() -> QosProfile {
        QosProfile::publisher_default()
            .durability(Durability::TransientLocal)
            .history(History::KeepLast { depth: 1 })
    }

    /// Running metrics: reliable, volatile (plain `ros2 topic echo` works), a short history.
    pub fn metrics() -> QosProfile {
        QosProfile::publisher_default().history(History::KeepLast { depth: 16 })
    }

    /// Visualization (markers, poses, maps): reliable, volatile, the latest few; they are
    /// decimated so that they never hold up the lockstep.
    pub fn viz() -> QosProfile {
        QosProfile::publisher_default().history(History::KeepLast { depth: 4 })
    }

    /// Target states, published ahead of the world: reliable, transient-local, deep enough
    /// for the whole look-ahead.
    pub fn target_states() -> QosProfile {
        QosProfile::publisher_default()
            .durability(Durability::TransientLocal)
            .history(History::KeepLast {
                depth: 2 * argus_runtime::TARGET_LOOKAHEAD as usize,
            })
    }
}

/// The topic `name` (absolute, e.g. `/uav_0/sensing`) of wire type `T`.
pub fn topic<T: RosType>(node: &Node, name: &str, qos: &QosProfile) -> Result<Topic> {
    let parsed = Name::parse(name).with_context(|| format!("bad topic name {name}"))?;
    let (package, name) = T::package_and_name();
    let topic = node.create_topic(&parsed, MessageTypeName::new(package, name), qos);
    #[cfg(not(feature = "zenoh"))]
    let topic = topic.with_context(|| format!("cannot create topic {name}"))?;
    Ok(topic)
}

/// A publisher of `T` on topic `name`.
pub fn publisher<T: RosType + serde::Serialize>(
    node: &mut Node,
    name: &str,
    qos: &QosProfile,
) -> Result<Publisher<T>> {
    let t = topic::<T>(node, name, qos)?;
    node.create_publisher(&t, None)
        .map_err(|e| anyhow::anyhow!("{e:?}"))
        .with_context(|| format!("cannot publish on {name}"))
}

/// A subscription to `T` on topic `name`.
pub fn subscription<T: RosType + serde::de::DeserializeOwned + 'static>(
    node: &mut Node,
    name: &str,
    qos: &QosProfile,
) -> Result<Subscription<T>> {
    let t = topic::<T>(node, name, qos)?;
    node.create_subscription(&t, None)
        .map_err(|e| anyhow::anyhow!("{e:?}"))
        .with_context(|| format!("cannot subscribe to {name}"))
}

/// Topic names, per REP-144: one namespace per UAV.
pub mod names {
    /// The mission spec (world -> all).
    pub const MISSION: &str = "/argus/mission";
    /// Running metrics (world -> all).
    pub const METRICS: &str = "/world/metrics";
    /// The same figures as `std_msgs/Float64MultiArray` `[step, eta, sigma, beta]`.
    pub const SCORE: &str = "/world/score";
    /// Target states (target_sim -> world).
    pub const TARGET_STATES: &str = "/targets/states";

    /// World markers (`visualization_msgs/MarkerArray`).
    pub const MARKERS: &str = "/world/markers";
    /// Transforms `map` -> `uav_N` (`tf2_msgs/TFMessage`).
    pub const TF: &str = "/tf";

    /// World -> all: UAV `id`'s pose (`geometry_msgs/PoseStamped`).
    pub fn pose(id: u16) -> String {
        format!("/uav_{id}/pose")
    }
    /// UAV `id`'s merged cell-recency map (`nav_msgs/OccupancyGrid`).
    pub fn map(id: u16) -> String {
        format!("/uav_{id}/map")
    }

    /// The namespace of UAV `id`.
    pub fn uav_ns(id: u16) -> String {
        format!("/uav_{id}")
    }
    /// World -> UAV `id`: its sensing.
    pub fn sensing(id: u16) -> String {
        format!("/uav_{id}/sensing")
    }
    /// World -> UAV `id`: the relayed tiles.
    pub fn inbox(id: u16) -> String {
        format!("/uav_{id}/inbox")
    }
    /// UAV `id` -> world: its map delta.
    pub fn map_tiles(id: u16) -> String {
        format!("/uav_{id}/map_tiles")
    }
    /// UAV `id` -> world: its action.
    pub fn action(id: u16) -> String {
        format!("/uav_{id}/action")
    }
}

/// The default log filter. `ros2_client::node` reports every matched-count query made before
/// discovery has completed as an error; the nodes poll those counts while peers join.
/// ONNX Runtime's own INFO lines (about 110 per session) are left out too.
/// ros2-client echoes every `/rosout` message to tracing as `[rosout] ...`: left out too.
pub const DEFAULT_LOG_FILTER: &str = "info,rustdds=error,ros2_client=warn,ros2_client::node=off,\
                                      ros2_client::distributions=error,ros2_client::rosout=off,\
                                      ort=warn,zenoh=warn";

/// Logs to stderr and, once the node exists, to `/rosout`; `RUST_LOG` overrides
/// [`DEFAULT_LOG_FILTER`].
pub fn init_logging() {
    use tracing_subscriber::layer::SubscriberExt as _;
    use tracing_subscriber::util::SubscriberInitExt as _;
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| DEFAULT_LOG_FILTER.into());
    let stderr = tracing_subscriber::fmt::layer()
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_writer(std::io::stderr);
    let _ = tracing_subscriber::registry()
        .with(filter)
        .with(stderr)
        .with(crate::rosout::RosoutLayer)
        .try_init();
}

/// What this process has used so far: CPU time in user and kernel mode (seconds) and its
/// peak resident memory (KiB), from `getrusage`.
pub fn resources() -> (f64, f64, i64) {
    // SAFETY: getrusage fills the zeroed struct it is given.
    let usage = unsafe {
        let mut u: libc::rusage = std::mem::zeroed();
        libc::getrusage(libc::RUSAGE_SELF, &mut u);
        u
    };
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 / 1e6;
    (secs(usage.ru_utime), secs(usage.ru_stime), usage.ru_maxrss)
}

/// Logs [`resources`] (`bench/runtime.sh` reads the line from every node's log).
pub fn log_resources() {
    let (user, sys, rss) = resources();
    let ms = |s: f64| (s * 1e3).round() / 1e3;
    tracing::info!(
        cpu_user_s = ms(user),
        cpu_sys_s = ms(sys),
        max_rss_kib = rss,
        "resources"
    );
}

/// Resolves on SIGINT or SIGTERM.
pub async fn shutdown_signal() {
    let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
        .expect("cannot install a SIGTERM handler");
    tokio::select! {
        _ = tokio::signal::ctrl_c() => {}
        _ = term.recv() => {}
    }
}

/// A single-threaded tokio runtime for a node (Zenoh refuses tokio's current-thread
/// scheduler: there, a multi-thread one with one worker).
pub fn runtime() -> Result<tokio::runtime::Runtime> {
    #[cfg(not(feature = "zenoh"))]
    let mut builder = tokio::runtime::Builder::new_current_thread();
    #[cfg(feature = "zenoh")]
    let mut builder = {
        let mut b = tokio::runtime::Builder::new_multi_thread();
        b.worker_threads(1);
        b
    };
    builder
        .enable_all()
        .build()
        .context("cannot start the tokio runtime")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_domain_id_is_checked() {
        assert_eq!(domain_id_from(None).unwrap(), 0);
        assert_eq!(domain_id_from(Some("")).unwrap(), 0);
        assert_eq!(domain_id_from(Some("42")).unwrap(), 42);
        for bad in ["233", "-1", "x"] {
            let e = domain_id_from(Some(bad)).unwrap_err().to_string();
            assert!(e.contains("ROS_DOMAIN_ID") && e.contains("0..=232"), "{e}");
        }
    }
}
