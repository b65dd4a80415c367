//! The world's lockstep loop over any transport: what `world_node` runs over DDS and the
//! channel tests run over in-process channels.

use crate::WorldRuntime;
use argus_msgs::{
    InboxMsg, MapTilesMsg, MissionMetricsMsg, SensingMsg, TargetStatesMsg, UavActionMsg,
};
use std::future::Future;
use std::time::{Duration, Instant};

/// A message the world can receive.
#[derive(Clone, Debug, PartialEq)]
pub enum Incoming {
    /// A UAV's published tiles.
    Tiles(MapTilesMsg),
    /// A UAV's action.
    Action(UavActionMsg),
    /// The target simulation's positions for a step.
    Targets(TargetStatesMsg),
    /// A message the transport refused before the runtime saw it (undecodable, or on the
    /// wrong UAV's topic), with the reason.
    Rejected(String),
}

/// How the world moves the world's messages.
pub trait WorldLink {
    /// Sends a UAV its sensing.
    fn send_sensing(&mut self, msg: SensingMsg);
    /// Sends a UAV what the relay has for it.
    fn send_inbox(&mut self, msg: InboxMsg);
    /// Publishes the running figures.
    fn send_metrics(&mut self, msg: MissionMetricsMsg);
    /// Sees the world after each step (visualization, recording); nothing by default.
    fn observe(&mut self, _world: &WorldRuntime) {}
    /// The next incoming message, or `None` once `until` has passed (or nothing can arrive
    /// any more).
    fn recv(&mut self, until: Instant) -> impl Future<Output = Option<Incoming>>;
}

/// The clock of a mission.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Pace {
    /// Each phase waits for every present UAV, up to `deadline`; the outcome depends only on
    /// the seed.
    Lockstep {
        /// The longest a phase waits.
        deadline: Duration,
    },
    /// One step every `period`; whatever has not arrived by the step's end is missed.
    RealTime {
        /// The step period.
        period: Duration,
    },
}

/// Why a mission could not run to its end.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MissionError {
    /// The target simulation did not deliver a step's positions in time.
    #[error("target_sim_node: no target states for step {step} within the deadline")]
    Targets {
        /// The step whose positions were missing.
        step: u32,
    },
}

/// Runs the mission to its end over `link`: at each step the sensing, the tiles (phase 2),
/// the relayed inboxes, the actions (phase 4), then the world advances and the figures are
/// published. At the last step the UAVs still sense and exchange tiles, as in the in-process
/// simulator. Refused messages are counted by the runtime and change nothing. Returns each
/// step's wall time (sensing sent to world advanced) in microseconds.
pub async fn drive(
    world: &mut WorldRuntime,
    link: &mut impl WorldLink,
    pace: Pace,
) -> Result<Vec<u64>, MissionError> {
    link.send_metrics(world.metrics_msg());
    link.observe(world);
    let mut step_us = Vec::with_capacity(world.config().steps as usize);
    loop {
        let start = Instant::now();
        let phase_until = |now: Instant| match pace {
            Pace::Lockstep { deadline } => now + deadline,
            Pace::RealTime { period } => start + period,
        };
        for s in world.sensing() {
            link.send_sensing(s);
        }
        collect(world, link, phase_until(Instant::now()), |w| {
            w.all_tiles_in()
        })
        .await;
        for r in 0..world.config().uavs as u16 {
            let inbox = world.relay_for(r);
            link.send_inbox(inbox);
        }
        if world.is_done() {
            return Ok(step_us);
        }
        collect(world, link, phase_until(Instant::now()), |w| {
            w.all_actions_in() && w.targets_ready()
        })
        .await;
        if !world.targets_ready() {
            // The UAVs have answered or timed out; give the target simulation its own deadline.
            collect(world, link, phase_until(Instant::now()), |w| {
                w.targets_ready()
            })
            .await;
        }
        if !world.advance() {
            return Err(MissionError::Targets {
                step: world.step() + 1,
            });
        }
        step_us.push(start.elapsed().as_micros() as u64);
        let figures = world.metrics_msg();
        if figures.step.is_multiple_of(50) {
            tracing::info!(step = figures.step, eta = figures.eta, "progress");
        }
        link.send_metrics(figures);
        link.observe(world);
        if let Pace::RealTime { period } = pace {
            let end = start + period;
            while let Some(msg) = link.recv(end).await {
                take(world, msg);
            }
        }
    }
}

async fn collect(
    world: &mut WorldRuntime,
    link: &mut impl WorldLink,
    until: Instant,
    done: impl Fn(&WorldRuntime) -> bool,
) {
    while !done(world) {
        match link.recv(until).await {
            Some(msg) => take(world, msg),
            None => return,
        }
    }
}

fn take(world: &mut WorldRuntime, msg: Incoming) {
    let result = match msg {
        Incoming::Tiles(m) => world.on_tiles(m),
        Incoming::Action(m) => world.on_action(m),
        Incoming::Targets(m) => world.on_targets(m),
        Incoming::Rejected(why) => {
            world.count_rejected();
            tracing::warn!("refused a message: {why}");
            return;
        }
    };
    if let Err(e) = result {
        tracing::warn!("refused a message: {e}");
    }
}
