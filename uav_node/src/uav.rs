//! `uav_node`: one UAV's process. It holds its own agent (maps, memory, stream) and policy,
//! takes its sensing and inbox from the world, and publishes its map delta and its action.

use anyhow::{anyhow, bail, Context as _, Result};
use argus_args::{Exec, PolicyArg};
use argus_core::PolicyFactory;
use argus_msgs::std_types::{OccupancyGrid, Time};
use argus_msgs::{InboxMsg, MapTilesMsg, SensingMsg, UavActionMsg};
use argus_ros::dds::{self, names, qos, NetworkArgs};
use argus_ros::mission;
use argus_ros::viz;
use argus_ros::{Publisher, Subscription};
use argus_runtime::{Counters, UavRuntime};
use clap::Parser;
use futures::StreamExt;

/// Options of `uav_node`.
#[derive(Parser, Debug)]
#[command(
    name = "uav_node",
    about = "One UAV of an Argus mission, with its own maps and policy."
)]
pub struct UavArgs {
    /// This UAV's id, below the mission's number of UAVs.
    #[arg(long)]
    pub id: u16,
    /// The policy: `onnx:PATH` (run by ONNX Runtime) or a baseline (random, random-waypoint,
    /// a-cmommt, p-cmommt, pamts).
    #[arg(long, default_value = "onnx:models/policy.onnx")]
    pub policy: PolicyArg,
    /// How an ONNX policy picks its action from the probabilities.
    #[arg(long, value_enum, default_value_t = Exec::Sample)]
    pub exec: Exec,
    /// The mission and this node's key.
    #[command(flatten)]
    pub creds: mission::CredentialArgs,
    /// Timeouts.
    #[command(flatten)]
    pub join: mission::JoinArgs,
    /// Network interfaces.
    #[command(flatten)]
    pub net: NetworkArgs,
    /// Check the options (load the policy) and exit, without joining any mission.
    #[arg(long)]
    pub check: bool,
}

/// How a uav_node run ended.
#[derive(Debug)]
pub enum UavOutcome {
    /// It took part until the last step; what it refused.
    Completed(Counters),
    /// Stopped by a signal.
    Interrupted,
    /// `--check`: the options are valid.
    Checked,
}

/// Runs `uav_node` with `args`.
pub fn run(args: UavArgs) -> Result<UavOutcome> {
    let policy = args.policy.load(args.exec)?;
    let key = args.creds.key()?;
    if args.check {
        return Ok(UavOutcome::Checked);
    }
    let id = args.id;
    dds::runtime()?.block_on(async {
        let context = dds::context(&args.net)?;
        let watchdog = dds::DdsWatchdog::start();
        let parameters = [
            ("mission".to_owned(), dds::ParameterValue::String(args.creds.mission.clone())),
            ("id".to_owned(), dds::ParameterValue::Integer(i64::from(id))),
            ("policy".to_owned(), dds::ParameterValue::String(args.policy.to_string())),
            ("exec".to_owned(), dds::ParameterValue::String(format!("{:?}", args.exec).to_lowercase())),
        ];
        let (mut node, spinner) = dds::node(&context, &names::uav_ns(id), "uav_node", &parameters)?;
        let mission::Joined {
            mission_id,
            config,
            viz_every,
        } = mission::join(
            &mut node,
            args.join.join_timeout(),
            &watchdog,
            &args.creds.as_role(argus_auth::Role::Uav(id), &key),
        )
        .await?;
        if u32::from(id) >= config.uavs {
            bail!("--id = {id}: must be below the mission's number of UAVs ({})", config.uavs);
        }
        policy.check(&config)?;
        tracing::info!(mission_id, id, policy = %args.policy, "joined the mission");
        let steps = config.steps;
        let incarnation = argus_ros::mission::fresh_id();
        tracing::info!(incarnation, "this process's incarnation");
        let mut uav = UavRuntime::new(
            config.clone(),
            mission_id,
            id,
            incarnation,
            policy.build(&config, id),
        )
        .with_key(key);
        let step_qos = qos::per_step();
        let sensing: Subscription<SensingMsg> = dds::subscription::<SensingMsg>(&mut node, &names::sensing(id), &step_qos)?;
        let inbox: Subscription<InboxMsg> = dds::subscription::<InboxMsg>(&mut node, &names::inbox(id), &step_qos)?;
        let tiles: Publisher<MapTilesMsg> = dds::publisher::<MapTilesMsg>(&mut node, &names::map_tiles(id), &step_qos)?;
        let action: Publisher<UavActionMsg> = dds::publisher::<UavActionMsg>(&mut node, &names::action(id), &step_qos)?;
        let map: Publisher<OccupancyGrid> = dds::publisher::<OccupancyGrid>(&mut node, &names::map(id), &qos::viz())?;
        let mut sensing_in = Box::pin(sensing.async_stream());
        let mut inbox_in = Box::pin(inbox.async_stream());
        let idle = args.join.idle_timeout();
        let shutdown = dds::shutdown_signal();
        tokio::pin!(shutdown);
        // After the last inbox: answer repeats of it (the world resends until it has every
        // acknowledgement) for this long, then leave.
        let mut finished: Option<tokio::time::Instant> = None;
        let mut mapped: Option<u32> = None;
        let linger = std::time::Duration::from_millis(1000);
        // The last time this mission's world was heard from: what is refused (another
        // mission's traffic, forgeries) does not keep a UAV whose world is gone waiting.
        let mut heard = tokio::time::Instant::now();
        let outcome = loop {
            let until_idle = match finished {
                Some(at) => at + linger,
                None => heard + idle,
            };
            tokio::select! {
                r = sensing_in.next() => match r {
                    Some(Ok((msg, _))) => match uav.on_sensing(msg) {
                        Ok(out) => {
                            heard = tokio::time::Instant::now();
                            if let Err(e) = tiles.publish(out) {
                                break Err(anyhow!("cannot publish tiles: {e:?}"));
                            }
                        }
                        Err(e) => refused("a sensing message", &e),
                    },
                    Some(Err(e)) => tracing::warn!("refused an undecodable sensing message: {e:?}"),
                    None => break Err(anyhow!("the sensing topic closed")),
                },
                r = inbox_in.next() => match r {
                    Some(Ok((msg, _))) => {
                        let step = msg.step;
                        let answer = uav.on_inbox(msg);
                        if answer.is_ok() {
                            heard = tokio::time::Instant::now();
                        }
                        match answer {
                            // The last step takes no action; the answer acknowledges the inbox.
                            Ok(out) if step >= steps => {
                                if let Err(e) = action.publish(out) {
                                    tracing::warn!("cannot acknowledge the last inbox: {e:?}");
                                }
                                finished.get_or_insert_with(tokio::time::Instant::now);
                            }
                            Ok(out) => {
                                if let Err(e) = action.publish(out) {
                                    break Err(anyhow!("cannot publish the action: {e:?}"));
                                }
                                // Once per step: a repeated inbox gets its action again, not
                                // another map.
                                if viz_every > 0 && step.is_multiple_of(viz_every) && mapped != Some(step) {
                                    mapped = Some(step);
                                    let grid = viz::recency_map(uav.agent().knowledge(), step, Time::now());
                                    if let Err(e) = map.publish(grid) {
                                        tracing::warn!("cannot publish the map: {e:?}");
                                    }
                                }
                            }
                            Err(e) => refused("an inbox", &e),
                        }
                    }
                    Some(Err(e)) => tracing::warn!("refused an undecodable inbox: {e:?}"),
                    None => break Err(anyhow!("the inbox topic closed")),
                },
                _ = tokio::time::sleep_until(until_idle) => {
                    if finished.is_some() {
                        break Ok(UavOutcome::Completed(uav.counters().clone()));
                    }
                    let step = uav.agent().step();
                    break Err(anyhow!("nothing from world_node for {} s (at step {step})", idle.as_secs()));
                }
                _ = watchdog.lost() => break Err(watchdog.error()),
                _ = &mut shutdown => break Ok(UavOutcome::Interrupted),
            }
        };
        drop((sensing_in, inbox_in));
        drop((sensing, inbox, tiles, action, map));
        dds::close(node, spinner, context).await;
        outcome
    })
    .context(format!("uav_node {id}"))
}

/// Logs a refused message: another mission's (expected where missions share a domain) at
/// debug level, anything else as a warning.
fn refused(what: &str, e: &argus_msgs::WireError) {
    match e {
        argus_msgs::WireError::Mission { .. } => tracing::debug!("refused {what}: {e}"),
        _ => tracing::warn!("refused {what}: {e}"),
    }
}
