//! The in-process run of the protocol with a given set of missing messages: the reference a
//! faulty distributed run is held against. Given the misses a world recorded (a UAV that
//! died, answered late or lost messages), it replays the same mission in one thread, the
//! world doing without exactly those messages, and must give the same tracks and metrics.

use crate::{Miss, Missed, MissionReport, UavRuntime, WorldRuntime};
use argus_core::{ConfigError, MissionConfig, PolicyFactory};
use std::collections::HashSet;

/// Runs the mission of `config` with one [`UavRuntime`] per UAV and the world's own targets,
/// dropping the tiles and actions that `misses` lists (a [`Missed::TilesLate`] is taken after
/// the relay). Every UAV senses, merges and acts as its live process did: not at all at a
/// [`Missed::Sensing`], and only senses at a [`Missed::Inbox`].
pub fn replay(
    config: &MissionConfig,
    policies: &dyn PolicyFactory,
    misses: &[Miss],
) -> Result<MissionReport, ConfigError> {
    const MISSION: u64 = 1;
    let mut world = WorldRuntime::new(config.clone(), MISSION)?;
    let missed: HashSet<(u32, u16, Missed)> =
        misses.iter().map(|m| (m.step, m.uav, m.what)).collect();
    let mut uavs: Vec<UavRuntime> = (0..config.uavs as u16)
        .map(|id| UavRuntime::new(config.clone(), MISSION, id, 1, policies.build(config, id)))
        .collect();
    loop {
        let step = world.step();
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
