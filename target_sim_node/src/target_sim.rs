//! `target_sim_node`: simulates the mission's targets from its seed and publishes their
//! states ahead of the world, following the world's clock (the metrics topic).

use anyhow::{anyhow, Result};
use argus_msgs::TargetStatesMsg;
use argus_ros::dds::{self, names, qos, NetworkArgs};
use argus_ros::mission;
use argus_ros::Publisher;
use argus_runtime::TargetSimRuntime;
use clap::Parser;
use futures::StreamExt;
use std::time::Duration;

/// Options of `target_sim_node`.
#[derive(Parser, Debug)]
#[command(name = "target_sim_node", about = "The targets of an Argus mission.")]
pub struct TargetSimArgs {
    /// The mission and this node's key.
    #[command(flatten)]
    pub creds: mission::CredentialArgs,
    /// Timeouts.
    #[command(flatten)]
    pub join: mission::JoinArgs,
    /// Network interfaces.
    #[command(flatten)]
    pub net: NetworkArgs,
}

/// Runs `target_sim_node`; `Ok(true)` when the mission completed, `Ok(false)` on a signal.
pub fn run(args: TargetSimArgs) -> Result<bool> {
    let key = args.creds.key()?;
    dds::runtime()?.block_on(async {
        let context = dds::context(&args.net)?;
        let watchdog = dds::DdsWatchdog::start();
        let parameters = [(
            "mission".to_owned(),
            dds::ParameterValue::String(args.creds.mission.clone()),
        )];
        let (mut node, spinner) = dds::node(&context, "/", "target_sim_node", &parameters)?;
        let mission::Joined {
            mission_id, config, ..
        } = mission::join(
            &mut node,
            args.join.join_timeout(),
            &watchdog,
            &args.creds.as_role(argus_auth::Role::TargetSim, &key),
        )
        .await?;
        tracing::info!(mission_id, targets = config.targets, "joined the mission");
        let mut sim = TargetSimRuntime::new(&config, mission_id).with_key(key);
        let states: Publisher<TargetStatesMsg> = dds::publisher::<TargetStatesMsg>(&mut node, names::TARGET_STATES, &qos::target_states())?;
        let metrics = mission::metrics(&mut node)?;
        let publish_ahead = |sim: &mut TargetSimRuntime, step: u32| -> Result<()> {
            for s in sim.states_ahead_of(step) {
                states
                    .publish(s)
                    .map_err(|e| anyhow::anyhow!("cannot publish target states: {e:?}"))?;
            }
            Ok(())
        };
        publish_ahead(&mut sim, 0)?;
        let mut clock = Box::pin(metrics.async_stream());
        let idle = args.join.idle_timeout();
        let shutdown = dds::shutdown_signal();
        tokio::pin!(shutdown);
        // The last time this mission's world was heard from: what is refused (another
        // mission's traffic, forgeries) does not keep the node waiting for a world that is gone.
        let mut heard = tokio::time::Instant::now();
        let outcome = loop {
            tokio::select! {
                r = clock.next() => match r {
                    Some(Ok((m, _))) => match sim.clock(m).inspect(|_| heard = tokio::time::Instant::now()) {
                        Ok(step) if step >= config.steps => {
                            // Stay a moment so the world keeps every state it was sent.
                            tokio::time::sleep(Duration::from_millis(300)).await;
                            break Ok(true);
                        }
                        Ok(step) => {
                            if step.is_multiple_of(PROGRESS_EVERY) {
                                tracing::info!(step, "progress");
                            }
                            if let Err(e) = publish_ahead(&mut sim, step) {
                                break Err(e);
                            }
                        }
                        Err(e @ argus_msgs::WireError::Mission { .. }) => tracing::debug!("refused metrics: {e}"),
                        Err(e) => tracing::warn!("refused metrics: {e}"),
                    },
                    Some(Err(e)) => tracing::warn!("refused undecodable metrics: {e:?}"),
                    None => break Err(anyhow!("the metrics topic closed")),
                },
                _ = tokio::time::sleep_until(heard + idle) => {
                    break Err(anyhow!("nothing from world_node for {} s", idle.as_secs()));
                }
                _ = watchdog.lost() => break Err(watchdog.error()),
                _ = &mut shutdown => break Ok(false),
            }
        };
        drop(clock);
        drop((states, metrics));
        dds::close(node, spinner, context).await;
        outcome
    })
}

/// The node logs `progress step=N` every this many steps (on stderr and `/rosout`).
const PROGRESS_EVERY: u32 = 100;
