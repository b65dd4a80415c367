//! What `uav_node` and `target_sim_node` share: joining the mission the world publishes.

use crate::dds::{self, names, qos};
use anyhow::{bail, Result};
use argus_core::MissionConfig;
use argus_msgs::{MissionMetricsMsg, MissionSpecMsg};
use clap::Args;
use futures::StreamExt;
use ros2_client::{Node, Subscription};
use std::time::Duration;

/// How long a node following the world waits.
#[derive(Args, Debug, Clone)]
pub struct JoinArgs {
    /// How long to wait for the mission, in seconds (1..=86400).
    #[arg(long, default_value_t = 60, value_parser = clap::value_parser!(u64).range(1..=86_400))]
    pub join_timeout_s: u64,
    /// Give up when the world has sent nothing for this long, in seconds (1..=86400).
    #[arg(long, default_value_t = 30, value_parser = clap::value_parser!(u64).range(1..=86_400))]
    pub idle_timeout_s: u64,
}

impl JoinArgs {
    /// The join timeout.
    pub fn join_timeout(&self) -> Duration {
        Duration::from_secs(self.join_timeout_s)
    }

    /// The idle timeout.
    pub fn idle_timeout(&self) -> Duration {
        Duration::from_secs(self.idle_timeout_s)
    }
}

/// The mission a node joined.
#[derive(Clone, Debug)]
pub struct Joined {
    /// Its id.
    pub mission_id: u64,
    /// Its configuration.
    pub config: MissionConfig,
    /// Visualization every this many steps (0: none).
    pub viz_every: u32,
}

/// Waits for the world's mission spec (transient-local, so it arrives even if the world
/// published it before this node started). Invalid specs are refused, logged, and waited past.
/// Gives up, with [`dds::DdsWatchdog::error`], if this process's DDS threads end meanwhile.
pub async fn join(
    node: &mut Node,
    timeout: Duration,
    watchdog: &dds::DdsWatchdog,
) -> Result<Joined> {
    let sub = dds::subscription::<MissionSpecMsg>(node, names::MISSION, &qos::latched())?;
    let mut specs = std::pin::pin!(sub.async_stream());
    let wait = async {
        while let Some(r) = specs.next().await {
            match r.map_err(|e| format!("{e:?}")).and_then(|(m, _)| {
                m.config()
                    .map(|config| Joined {
                        mission_id: m.mission_id,
                        config,
                        viz_every: m.viz_every,
                    })
                    .map_err(|e| e.to_string())
            }) {
                Ok(joined) => return Some(joined),
                Err(e) => tracing::warn!("refused a mission spec: {e}"),
            }
        }
        None
    };
    let wait = async {
        tokio::select! {
            r = wait => Ok(r),
            _ = watchdog.lost() => Err(watchdog.error()),
        }
    };
    match tokio::time::timeout(timeout, wait).await {
        Ok(Err(lost)) => Err(lost),
        Ok(Ok(Some(joined))) => Ok(joined),
        Ok(Ok(None)) => bail!("the mission topic {} closed", names::MISSION),
        Err(_) => bail!(
            "no mission on {} within {} s: is world_node running in this network namespace \
             and ROS_DOMAIN_ID?",
            names::MISSION,
            timeout.as_secs()
        ),
    }
}

/// The metrics subscription (the world's clock, for nodes that follow it).
pub fn metrics(node: &mut Node) -> Result<Subscription<MissionMetricsMsg>> {
    dds::subscription::<MissionMetricsMsg>(node, names::METRICS, &qos::metrics())
}

/// A fresh 64-bit id from the clock and the process id: a mission id, or a process's
/// incarnation, that a restarted process does not repeat.
pub fn fresh_id() -> u64 {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    nanos ^ (u64::from(std::process::id()) << 40)
}
