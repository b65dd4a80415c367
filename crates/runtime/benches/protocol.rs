//! What authentication costs the protocol: a whole 5-UAV PAMTS mission (200 steps) driven
//! through the world's and the UAVs' runtimes by direct calls (no transport), without and with
//! the mission's credentials (every message tagged and checked, docs/security.md).
//!
//! After the criterion group it prints the map bytes each UAV publishes and is relayed per
//! step at 5, 20 and 50 UAVs (Random policy, 200 steps, the 50 x 50 grid): the relay's
//! bandwidth as the swarm grows, without a transport.
//!
//! Run: `cargo bench -p argus_runtime --bench protocol -- --warm-up-time 1 --measurement-time 5`.

use argus_auth::{Key, MissionKeys, Role};
use argus_core::{MissionConfig, PolicyFactory as _};
use argus_policies::PolicySpec;
use argus_runtime::{UavRuntime, WorldRuntime};
use criterion::{BatchSize, Criterion};

/// A world and its UAVs, with credentials or without.
fn mission(authenticated: bool) -> (WorldRuntime, Vec<UavRuntime>) {
    mission_of(&MissionConfig::default(), PolicySpec::Pamts, authenticated)
}

fn mission_of(
    cfg: &MissionConfig,
    policy: PolicySpec,
    authenticated: bool,
) -> (WorldRuntime, Vec<UavRuntime>) {
    let cfg = cfg.clone();
    let keys = MissionKeys::derive(&Key::from_bytes([1; 32]), "bench", cfg.uavs as u16).unwrap();
    let mut world = WorldRuntime::new(cfg.clone(), 1).unwrap();
    if authenticated {
        world = world.with_keys(keys.clone());
    }
    let uavs = (0..cfg.uavs as u16)
        .map(|id| {
            let u = UavRuntime::new(cfg.clone(), 1, id, 1, policy.build(&cfg, id));
            if authenticated {
                u.with_key(keys.of(Role::Uav(id)).unwrap().clone())
            } else {
                u
            }
        })
        .collect();
    (world, uavs)
}

/// Runs the mission to its end.
fn run((mut world, mut uavs): (WorldRuntime, Vec<UavRuntime>)) -> WorldRuntime {
    loop {
        for (u, s) in uavs.iter_mut().zip(world.sensing()) {
            world.on_tiles(u.on_sensing(s).unwrap()).unwrap();
        }
        for (i, u) in uavs.iter_mut().enumerate() {
            let inbox = world.relay_for(i as u16);
            let action = u.on_inbox(inbox).unwrap();
            if !world.is_done() {
                world.on_action(action).unwrap();
            }
        }
        if world.is_done() {
            return world;
        }
        world.advance();
        let _ = world.metrics_msg();
    }
}

fn main() {
    let mut c = Criterion::default().configure_from_args();
    let mut g = c.benchmark_group("protocol_5_uavs_200_steps");
    for (name, auth) in [("open", false), ("authenticated", true)] {
        g.bench_function(name, |b| {
            b.iter_batched(|| mission(auth), run, BatchSize::LargeInput)
        });
    }
    g.finish();
    c.final_summary();
    if std::env::args().any(|a| a == "--bench") {
        println!("uavs  published B/UAV/step  relayed B/UAV/step  (Random, 200 steps)");
        for uavs in [5u32, 20, 50] {
            let cfg = MissionConfig {
                uavs,
                ..MissionConfig::default()
            };
            let r = run(mission_of(&cfg, PolicySpec::RandomIid, false)).report();
            // Per step as bench/runtime.sh counts: over the steps run.
            let per = f64::from(uavs) * f64::from(r.steps_run);
            let relayed: usize = r.deliveries.iter().map(|d| d.bytes).sum();
            let tiles: usize = r.deliveries.iter().map(|d| d.tiles).sum();
            println!(
                "{uavs:<5} {:>22.0} {:>19.0}   ({:.1} tiles/UAV/step)",
                r.published_bytes as f64 / per,
                relayed as f64 / per,
                tiles as f64 / per
            );
        }
    }
}
