//! The world's lockstep loop over any transport: what `world_node` runs over DDS and the
//! channel tests run over in-process channels.

use crate::{PhaseTimes, WorldRuntime};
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
    /// One step every `period`: the tiles phase has the first half of it, the actions phase
    /// the rest, whatever any UAV does; what has not arrived by a phase's end is missed.
    RealTime {
        /// The step period.
        period: Duration,
    },
}

/// How long the world waits for the next step's target positions once the UAVs have
/// answered, whatever the pace.
pub const TARGETS_GRACE: Duration = Duration::from_secs(5);

/// How long the first step's tiles phase waits for every UAV, whatever the pace, unless the
/// caller says otherwise (`world_node` waits its `--join-timeout-s`): a UAV that has just
/// joined may not yet have matched the world's writers (discovery completes on each side on
/// its own), and the world asks again until it answers. Only an answer of this mission's
/// UAV counts: a transport's matched endpoints may be another mission's nodes.
pub const FIRST_CONTACT: Duration = Duration::from_secs(10);

impl Pace {
    /// When the tiles phase of a step that started at `start` ends; the first step's lasts
    /// at least `first_contact`.
    fn tiles_until(self, start: Instant, step: u32, first_contact: Duration) -> Instant {
        let until = match self {
            Pace::Lockstep { deadline } => Instant::now() + deadline,
            Pace::RealTime { period } => start + period / 2,
        };
        if step == 0 {
            until.max(start + first_contact)
        } else {
            until
        }
    }

    /// When the actions phase of a step that started at `start` ends, its tiles phase having
    /// ended at `tiles_end` (in real time, it has at least half a period).
    fn actions_until(self, start: Instant, tiles_end: Instant) -> Instant {
        match self {
            Pace::Lockstep { deadline } => Instant::now() + deadline,
            Pace::RealTime { period } => (start + period).max(tiles_end + period / 2),
        }
    }
}

/// When to send a phase's requests again to the UAVs that have not answered: the per-step
/// topics are best-effort, so a lost sensing, tiles, inbox or action is recovered by the
/// world asking again (the UAVs answer a repeat with their first answer). The first repeat
/// waits three times the usual time a phase takes (at least [`Resend::MIN`]), each further
/// one twice as long as the one before. Where most phases have needed a repeat lately (a lossy
/// network), every request goes out twice from the start.
#[derive(Clone, Copy, Debug)]
struct Resend {
    /// Smoothed time a phase took to complete when nothing was lost, in seconds.
    typical: f64,
    /// Smoothed share of the phases that needed a repeat.
    lossy: f64,
}

impl Resend {
    const MIN: Duration = Duration::from_millis(1);
    const MAX: Duration = Duration::from_millis(100);

    fn first(&self) -> Duration {
        Duration::from_secs_f64(3.0 * self.typical).clamp(Self::MIN, Self::MAX)
    }

    /// How many copies of each request to send.
    fn copies(&self) -> usize {
        if self.lossy > Self::LOSSY {
            2
        } else {
            1
        }
    }

    /// The share of phases needing a repeat above which requests go out twice.
    const LOSSY: f64 = 0.15;

    fn learn(&mut self, took: Duration, resent: bool) {
        if !resent {
            self.typical = 0.8 * self.typical + 0.2 * took.as_secs_f64();
        }
        self.lossy = 0.9 * self.lossy + 0.1 * f64::from(u8::from(resent));
    }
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
/// simulator, and their final answer only acknowledges the last inbox. Requests not answered
/// in time are sent again (a lossy network: each twice). Refused messages are counted by the
/// runtime and change nothing. The first step waits up to `first_contact` for every UAV
/// ([`FIRST_CONTACT`]). Returns each step's wall time (sensing sent to world advanced) in
/// microseconds.
pub async fn drive(
    world: &mut WorldRuntime,
    link: &mut impl WorldLink,
    pace: Pace,
    first_contact: Duration,
) -> Result<Vec<u64>, MissionError> {
    let mut step_us = Vec::new();
    drive_observed(world, link, pace, first_contact, |_, us| step_us.push(us)).await?;
    Ok(step_us)
}

/// [`drive`], calling `stepped(world, microseconds)` after every step (for a report written
/// as the mission goes).
pub async fn drive_observed<L: WorldLink>(
    world: &mut WorldRuntime,
    link: &mut L,
    pace: Pace,
    first_contact: Duration,
    mut stepped: impl FnMut(&WorldRuntime, u64),
) -> Result<(), MissionError> {
    link.send_metrics(world.metrics_msg());
    link.observe(world);
    let mut resend = Resend {
        typical: 0.001,
        lossy: 0.0,
    };
    loop {
        let start = Instant::now();
        let sensing = world.sensing();
        let copies = resend.copies();
        for s in &sensing {
            send_copies(copies, s.clone(), |m| link.send_sensing(m));
        }
        collect(
            world,
            link,
            pace.tiles_until(start, world.step(), first_contact),
            &mut resend,
            |w| w.all_tiles_in(),
            |w, link| {
                for i in w.tiles_missing() {
                    send_copies(copies, sensing[i as usize].clone(), |m| {
                        link.send_sensing(m)
                    });
                }
            },
        )
        .await;
        let tiles_end = Instant::now();
        let copies = resend.copies();
        for r in 0..world.config().uavs as u16 {
            send_copies(copies, world.relay_for(r), |m| link.send_inbox(m));
        }
        let relay_end = Instant::now();
        // Repeats are the inboxes the world made this step (it keeps them).
        let resend_inboxes = |w: &WorldRuntime, link: &mut L| {
            for i in w.actions_missing() {
                if let Some(inbox) = w.inbox(i) {
                    send_copies(copies, inbox.clone(), |m| link.send_inbox(m));
                }
            }
        };
        let until = pace.actions_until(start, tiles_end);
        if world.is_done() {
            // The UAVs acknowledge the last inbox, so that none is left without it.
            collect(
                world,
                link,
                until,
                &mut resend,
                |w| w.all_actions_in(),
                resend_inboxes,
            )
            .await;
            return Ok(());
        }
        collect(
            world,
            link,
            until,
            &mut resend,
            |w| w.all_actions_in() && w.targets_ready(),
            resend_inboxes,
        )
        .await;
        if !world.targets_ready() {
            // The UAVs have answered or timed out. The world cannot move without the targets'
            // positions: give the target simulation its own grace (a restarted
            // target_sim_node needs about a second to join again).
            collect(
                world,
                link,
                Instant::now() + TARGETS_GRACE,
                &mut resend,
                |w| w.targets_ready(),
                |_, _| {},
            )
            .await;
        }
        let actions_end = Instant::now();
        if !world.advance() {
            return Err(MissionError::Targets {
                step: world.step() + 1,
            });
        }
        let us = |a: Instant, b: Instant| {
            b.duration_since(a).as_micros().min(u128::from(u32::MAX)) as u32
        };
        world.record_phases(PhaseTimes {
            tiles: us(start, tiles_end),
            relay: us(tiles_end, relay_end),
            actions: us(relay_end, actions_end),
            advance: us(actions_end, Instant::now()),
        });
        stepped(world, start.elapsed().as_micros() as u64);
        link.send_metrics(world.metrics_msg());
        link.observe(world);
        if let Pace::RealTime { period } = pace {
            let end = (start + period).max(tiles_end + period / 2);
            while let Some(msg) = link.recv(end).await {
                take(world, msg);
            }
        }
    }
}

/// Sends `msg` `copies` times (at least once) through `send`.
fn send_copies<M: Clone>(copies: usize, msg: M, mut send: impl FnMut(M)) {
    for _ in 1..copies {
        send(msg.clone());
    }
    send(msg);
}

/// Takes messages until `done` or `until`, calling `again` to repeat the requests not yet
/// answered whenever a resend is due: `wait` after the later of the last repeat and the last
/// accepted answer (`wait` doubling with each repeat). Refused messages (another mission's,
/// forgeries) count for nothing: they neither hold back a resend nor stretch the phase past
/// `until`.
async fn collect<L: WorldLink>(
    world: &mut WorldRuntime,
    link: &mut L,
    until: Instant,
    resend: &mut Resend,
    done: impl Fn(&WorldRuntime) -> bool,
    again: impl Fn(&WorldRuntime, &mut L),
) {
    let began = Instant::now();
    let mut wait = resend.first();
    let mut next = began + wait;
    let mut resent = false;
    while !done(world) {
        let now = Instant::now();
        if now >= until {
            break;
        }
        if now >= next {
            again(world, link);
            resent = true;
            wait = (wait * 2).min(Resend::MAX);
            next = now + wait;
        }
        if let Some(msg) = link.recv(next.min(until)).await {
            if take(world, msg) {
                // Progress: the repeat waits for a pause in this mission's answers.
                next = next.max(Instant::now() + wait);
            }
        }
    }
    if done(world) {
        resend.learn(began.elapsed(), resent);
    }
}

/// Hands `msg` to the world; whether it was accepted.
fn take(world: &mut WorldRuntime, msg: Incoming) -> bool {
    let result = match msg {
        Incoming::Tiles(m) => world.on_tiles(m),
        Incoming::Action(m) => world.on_action(m),
        Incoming::Targets(m) => world.on_targets(m),
        Incoming::Rejected(why) => {
            world.count_rejected();
            tracing::warn!("refused a message: {why}");
            return false;
        }
    };
    match result {
        Ok(()) => true,
        Err(e) => {
            tracing::warn!("refused a message: {e}");
            false
        }
    }
}
