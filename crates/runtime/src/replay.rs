//! The in-process run of the protocol with a given set of missing messages: the reference a
//! faulty distributed run is held against. Given the misses a world recorded (a UAV that
//! died, answered late or lost messages), it replays the same mission in one thread, the
//! world doing without exactly those messages, and must give the same tracks and metrics.

use crate::{Miss, Missed, MissionReport, Rejoin, UavRuntime, WorldRuntime};
use argus_core::{ConfigError, MissionConfig, PolicyFactory};
use std::collections::{HashMap, HashSet};

/// Runs the mission of `config` with one [`UavRuntime`] per UAV and the world's own targets,
/// dropping the tiles and actions that `misses` lists (a [`Missed::TilesLate`] is taken after
/// the relay). Every UAV senses, merges and acts as its live process did: not at all at a
/// [`Missed::Sensing`], and only senses at a [`Missed::Inbox`].
pub fn replay(
    config: &MissionConfig,
    policies: &dyn PolicyFactory,
    misses: &[Miss],
) -> Result<MissionReport, ConfigError> {
    replay_with_rejoins(config, policies, misses, &[])
}

/// [`replay`] with restarted uav_nodes: at each rejoin's step a new process (a fresh
/// [`UavRuntime`] of that incarnation) takes the UAV's place before it senses, as a process
/// whose takeover tiles were its first did ([`Rejoin::first_tiles`]).
pub fn replay_with_rejoins(
    config: &MissionConfig,
    policies: &dyn PolicyFactory,
    misses: &[Miss],
    rejoins: &[Rejoin],
) -> Result<MissionReport, ConfigError> {
    const MISSION: u64 = 1;
    let mut world = WorldRuntime::new(config.clone(), MISSION)?;
    let missed: HashSet<(u32, u16, Missed)> =
        misses.iter().map(|m| (m.step, m.uav, m.what)).collect();
    let restarts: HashMap<(u32, u16), u64> = rejoins
        .iter()
        .map(|r| ((r.step, r.uav), r.incarnation))
        .collect();
    let uav = |id: u16, incarnation: u64| {
        UavRuntime::new(
            config.clone(),
            MISSION,
            id,
            incarnation,
            policies.build(config, id),
        )
    };
    let mut uavs: Vec<UavRuntime> = (0..config.uavs as u16).map(|id| uav(id, 1)).collect();
    loop {
        let step = world.step();
        for (id, u) in uavs.iter_mut().enumerate() {
            if let Some(&incarnation) = restarts.get(&(step, id as u16)) {
                *u = uav(id as u16, incarnation);
            }
        }
        let mut late = Vec::new();
        for (sensing, uav) in world.sensing().into_iter().zip(&mut uavs) {
            let id = sensing.uav;
            if missed.contains(&(step, id, Missed::Sensing)) {
                continue;
            }
            let tiles = uav
                .on_sensing(sensing)
                .expect("the world's sensing is valid");
            if missed.contains(&(step, id, Missed::TilesLate)) {
                late.push(tiles);
            } else if !missed.contains(&(step, id, Missed::Tiles)) {
                world.on_tiles(tiles).expect("a UAV's own tiles are valid");
            }
        }
        let inboxes: Vec<_> = (0..config.uavs as u16)
            .map(|r| world.relay_for(r))
            .collect();
        for tiles in late {
            world.on_tiles(tiles).expect("a UAV's own tiles are valid");
        }
        for (inbox, uav) in inboxes.into_iter().zip(&mut uavs) {
            let id = inbox.uav;
            if [Missed::Sensing, Missed::Inbox]
                .iter()
                .any(|&what| missed.contains(&(step, id, what)))
            {
                continue;
            }
            let action = uav.on_inbox(inbox).expect("the world's inbox is valid");
            if !world.is_done() && !missed.contains(&(step, id, Missed::Action)) {
                world
                    .on_action(action)
                    .expect("a UAV's own action is valid");
            }
        }
        if world.is_done() {
            return Ok(world.report());
        }
        world.advance();
    }
}
