//! What `uav_node` and `target_sim_node` share: joining the mission the world publishes.

use crate::dds::{self, names, qos};
use crate::{Node, Subscription};
use anyhow::{bail, Context as _, Result};
use argus_auth::{Key, Role};
use argus_core::MissionConfig;
use argus_msgs::{MissionMetricsMsg, MissionSpecMsg};
use clap::Args;
use futures::StreamExt;
use std::path::PathBuf;
use std::time::Duration;

/// The mission a node is started for, and its credentials (docs/security.md).
#[derive(Args, Debug, Clone)]
pub struct CredentialArgs {
    /// The mission's name (1..=64 characters of A-Z, a-z, 0-9, '_' and '-'): the node joins
    /// this mission and no other.
    #[arg(long, value_parser = mission_name)]
    pub mission: String,
    /// This node's mission key, 64 hexadecimal digits, from `world_node --write-keys DIR`:
    /// DIR/world.key for world_node, DIR/target_sim.key, DIR/uav_N.key for uav_node N.
    #[arg(long, value_name = "FILE")]
    pub key_file: Option<PathBuf>,
}

fn mission_name(s: &str) -> Result<String, String> {
    argus_auth::check_mission_name(s)
        .map(|()| s.to_owned())
        .map_err(|e| e.to_string())
}

impl CredentialArgs {
    /// The key from `--key-file`, which is required.
    pub fn key(&self) -> Result<Key> {
        let Some(path) = &self.key_file else {
            bail!(
                "--key-file FILE is required: make the mission's keys with \
                 `world_node --write-keys DIR --mission {} --set uavs=N`",
                self.mission
            );
        };
        Key::read(path).context("--key-file")
    }

    /// What the node joins with, as `role` holding `key`.
    pub fn as_role(&self, role: Role, key: &Key) -> Credentials {
        Credentials {
            mission: self.mission.clone(),
            role,
            key: key.clone(),
        }
    }
}

/// What a node joins with: the mission's name, its role and its key.
pub struct Credentials {
    /// The mission's name.
    pub mission: String,
    /// The node's role.
    pub role: Role,
    /// The node's key.
    pub key: Key,
}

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

/// Waits for the spec of the mission `creds` names (transient-local, so it arrives even if
/// the world published it before this node started). Specs of other missions, with tags that
/// do not verify under the node's key, or invalid, are refused, logged, and waited past.
/// Gives up, with [`dds::DdsWatchdog::error`], if this process's DDS threads end meanwhile.
pub async fn join(
    node: &mut Node,
    timeout: Duration,
    watchdog: &dds::DdsWatchdog,
    creds: &Credentials,
) -> Result<Joined> {
    let sub = dds::subscription::<MissionSpecMsg>(node, names::MISSION, &qos::latched())?;
    let mut specs = std::pin::pin!(sub.async_stream());
    let wait = async {
        while let Some(r) = specs.next().await {
            match r.map_err(|e| format!("{e:?}")).and_then(|(mut m, _)| {
                m.open(&creds.mission, creds.role, &creds.key)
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
            "no mission {:?} on {} within {} s: is its world_node running in this network \
             namespace and ROS_DOMAIN_ID, with the key folder this node's --key-file is from?",
            creds.mission,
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
