//! `intruder`: a node without the mission's credentials that attacks a running mission over
//! DDS (docs/security.md), for the system tests and for checking a deployment. It reads the
//! mission's id and configuration from `/argus/mission`, which anyone on the domain can, and
//! then until the mission ends or `--duration-s` passes:
//! - answers every sensing of UAV `--target` with forged tiles (every tile at version
//!   `u32::MAX`) and a forged action, with the incarnation copied from the UAV's own traffic;
//! - sends UAV `--target` forged sensing (another cell) and forged empty inboxes;
//! - replays every genuine action and tiles message of every UAV, unchanged;
//! - publishes forged target states ahead of the world, a forged `/world/metrics` at the
//!   mission's last step (which once made target_sim_node leave) and a forged mission spec
//!   of the same name.
//!
//! It prints how many messages of each kind it sent, as JSON, on stdout.

use anyhow::{anyhow, Result};
use argus_msgs::{
    InboxMsg, MapTilesMsg, MissionMetricsMsg, MissionSpecMsg, SensingMsg, TargetStatesMsg,
    UavActionMsg,
};
use argus_ros::dds::{self, names, qos, NetworkArgs};
use clap::Parser;
use futures::stream::{self, StreamExt};
use std::collections::{BTreeMap, HashSet};
use std::time::Duration;

/// Options of `intruder`.
#[derive(Parser, Debug)]
#[command(
    name = "intruder",
    about = "Forges and replays an Argus mission's traffic without its credentials."
)]
struct Args {
    /// The UAV whose traffic is forged.
    #[arg(long, default_value_t = 0)]
    target: u16,
    /// Give up after this many seconds (1..=3600).
    #[arg(long, default_value_t = 120, value_parser = clap::value_parser!(u64).range(1..=3600))]
    duration_s: u64,
    /// Network interfaces.
    #[command(flatten)]
    net: NetworkArgs,
}

/// What arrives from the mission.
enum Seen {
    Sensing(SensingMsg),
    Tiles(MapTilesMsg),
    Action(UavActionMsg),
    Metrics(MissionMetricsMsg),
}

fn main() -> Result<()> {
    dds::init_logging();
    let args = Args::parse();
    let sent = dds::runtime()?.block_on(run(&args))?;
    println!("{}", serde_json::to_string(&sent)?);
    Ok(())
}

fn publish<M: serde::Serialize>(p: &argus_ros::Publisher<M>, m: M, sent: &mut u64) {
    if p.publish(m).is_ok() {
        *sent += 1;
    }
}

async fn run(args: &Args) -> Result<BTreeMap<&'static str, u64>> {
    let context = dds::context(&args.net)?;
    let (mut node, spinner) = dds::node(&context, "/", "intruder", &[])?;
    let n = &mut node;
    let specs = dds::subscription::<MissionSpecMsg>(n, names::MISSION, &qos::latched())?;
    let real = tokio::time::timeout(Duration::from_secs(args.duration_s), async {
        Box::pin(specs.async_stream()).next().await
    })
    .await
    .map_err(|_| anyhow!("no mission spec within {} s", args.duration_s))?
    .ok_or_else(|| anyhow!("the mission topic closed"))?
    .map_err(|e| anyhow!("undecodable mission spec: {e:?}"))?
    .0;
    let config = real
        .config()
        .map_err(|e| anyhow!("the mission spec: {e}"))?;
    let (mission_id, t, uavs) = (real.mission_id, args.target, config.uavs as u16);
    tracing::info!(mission = %real.mission, mission_id, "forging");
    let step_qos = qos::per_step();
    let fake_spec = dds::publisher::<MissionSpecMsg>(n, names::MISSION, &qos::latched())?;
    let tiles_out = dds::publisher::<MapTilesMsg>(n, &names::map_tiles(t), &step_qos)?;
    let action_out = dds::publisher::<UavActionMsg>(n, &names::action(t), &step_qos)?;
    let sensing_out = dds::publisher::<SensingMsg>(n, &names::sensing(t), &step_qos)?;
    let inbox_out = dds::publisher::<InboxMsg>(n, &names::inbox(t), &step_qos)?;
    let metrics_out = dds::publisher::<MissionMetricsMsg>(n, names::METRICS, &qos::metrics())?;
    let targets_out =
        dds::publisher::<TargetStatesMsg>(n, names::TARGET_STATES, &qos::target_states())?;
    let mut replay_tiles = Vec::new();
    let mut replay_actions = Vec::new();
    let mut subs_tiles = Vec::new();
    let mut subs_actions = Vec::new();
    for i in 0..uavs {
        replay_tiles.push(dds::publisher::<MapTilesMsg>(
            n,
            &names::map_tiles(i),
            &step_qos,
        )?);
        replay_actions.push(dds::publisher::<UavActionMsg>(
            n,
            &names::action(i),
            &step_qos,
        )?);
        subs_tiles.push(dds::subscription::<MapTilesMsg>(
            n,
            &names::map_tiles(i),
            &step_qos,
        )?);
        subs_actions.push(dds::subscription::<UavActionMsg>(
            n,
            &names::action(i),
            &step_qos,
        )?);
    }
    let sensing_in = dds::subscription::<SensingMsg>(n, &names::sensing(t), &step_qos)?;
    let metrics_in = dds::subscription::<MissionMetricsMsg>(n, names::METRICS, &qos::metrics())?;

    let mut sent: BTreeMap<&'static str, u64> = BTreeMap::new();
    let mut forged_spec = real.clone();
    forged_spec.mission_id = mission_id.wrapping_add(1);
    forged_spec.auth = vec![0; forged_spec.auth.len()];
    publish(&fake_spec, forged_spec, sent.entry("spec").or_default());

    let mut all = Vec::new();
    all.push(
        sensing_in
            .async_stream()
            .filter_map(|r| async { r.ok().map(|(m, _)| Seen::Sensing(m)) })
            .boxed_local(),
    );
    all.push(
        metrics_in
            .async_stream()
            .filter_map(|r| async { r.ok().map(|(m, _)| Seen::Metrics(m)) })
            .boxed_local(),
    );
    for s in &subs_tiles {
        all.push(
            s.async_stream()
                .filter_map(|r| async { r.ok().map(|(m, _)| Seen::Tiles(m)) })
                .boxed_local(),
        );
    }
    for s in &subs_actions {
        all.push(
            s.async_stream()
                .filter_map(|r| async { r.ok().map(|(m, _)| Seen::Action(m)) })
                .boxed_local(),
        );
    }
    let mut seen = stream::select_all(all);
    let mut incarnation = 0u64;
    // What was replayed (its own replays come back on its subscriptions): kind, UAV, step.
    let mut replayed: HashSet<(bool, u16, u32)> = HashSet::new();
    let deadline = tokio::time::sleep(Duration::from_secs(args.duration_s));
    tokio::pin!(deadline);
    loop {
        let m = tokio::select! {
            m = seen.next() => match m { Some(m) => m, None => break },
            _ = &mut deadline => break,
        };
        match m {
            // Once per step, on the world's sensing (its own forgeries come back untagged).
            Seen::Sensing(s)
                if s.mission_id == mission_id
                    && s.auth != [0; 16]
                    && replayed.insert((true, u16::MAX, s.step)) =>
            {
                let step = s.step;
                let tiles = MapTilesMsg {
                    mission_id,
                    from_uav: t,
                    incarnation,
                    step,
                    version: u32::MAX,
                    tile_ids: vec![0],
                    tile_masks: vec![argus_core::maps::ALL_CELLS],
                    stamps: vec![(step + 1) as u16; argus_core::maps::TILE_CELLS],
                    ..MapTilesMsg::default()
                };
                publish(&tiles_out, tiles, sent.entry("tiles").or_default());
                let action = UavActionMsg {
                    mission_id,
                    uav: t,
                    incarnation,
                    step,
                    action: 1,
                    auth: [0xa5; 16],
                };
                publish(&action_out, action, sent.entry("action").or_default());
                let mut moved = s.clone();
                moved.x = (moved.x + 1) % config.grid_length as i32;
                moved.auth = [0; 16];
                publish(&sensing_out, moved, sent.entry("sensing").or_default());
                let inbox = InboxMsg {
                    mission_id,
                    uav: t,
                    step,
                    deltas: Vec::new(),
                    auth: [0; 16],
                };
                publish(&inbox_out, inbox, sent.entry("inbox").or_default());
                let ahead = TargetStatesMsg {
                    mission_id,
                    step: step + 2,
                    x: vec![0.5; config.targets as usize],
                    y: vec![0.5; config.targets as usize],
                    auth: [0; 16],
                };
                publish(&targets_out, ahead, sent.entry("targets").or_default());
                let end = MissionMetricsMsg {
                    mission_id,
                    step: config.steps,
                    ..MissionMetricsMsg::default()
                };
                publish(&metrics_out, end, sent.entry("metrics").or_default());
            }
            Seen::Tiles(m) if m.mission_id == mission_id && m.version != u32::MAX => {
                if m.from_uav == t {
                    incarnation = m.incarnation;
                }
                if !replayed.insert((true, m.from_uav, m.step)) {
                    continue;
                }
                if let Some(p) = replay_tiles.get(usize::from(m.from_uav)) {
                    publish(p, m, sent.entry("replayed_tiles").or_default());
                }
            }
            Seen::Action(m) if m.mission_id == mission_id && m.auth != [0xa5; 16] => {
                if !replayed.insert((false, m.uav, m.step)) {
                    continue;
                }
                if let Some(p) = replay_actions.get(usize::from(m.uav)) {
                    publish(p, m, sent.entry("replayed_actions").or_default());
                }
            }
            Seen::Metrics(m)
                if m.mission_id == mission_id && m.step >= config.steps && m.auth != [0; 16] =>
            {
                break
            }
            _ => {}
        }
    }
    drop(seen);
    drop((subs_tiles, subs_actions, replay_tiles, replay_actions));
    drop((
        fake_spec,
        tiles_out,
        action_out,
        sensing_out,
        inbox_out,
        metrics_out,
        targets_out,
    ));
    drop((sensing_in, metrics_in, specs));
    dds::close(node, spinner, context).await;
    Ok(sent)
}
