//! What authentication costs the protocol: a whole 5-UAV PAMTS mission (200 steps) driven
//! through the world's and the UAVs' runtimes by direct calls (no transport), without and with
//! the mission's credentials (every message tagged and checked, docs/security.md).
//!
//! Run: `cargo bench -p argus_runtime --bench protocol -- --warm-up-time 1 --measurement-time 5`.

use argus_auth::{Key, MissionKeys, Role};
use argus_core::{MissionConfig, PolicyFactory as _};
use argus_policies::PolicySpec;
use argus_runtime::{UavRuntime, WorldRuntime};
use criterion::{BatchSize, Criterion};

/// A world and its UAVs, with credentials or without.
fn mission(authenticated: bool) -> (WorldRuntime, Vec<UavRuntime>) {
    let cfg = MissionConfig::default();
    let keys = MissionKeys::derive(&Key::from_bytes([1; 32]), "bench", cfg.uavs as u16).unwrap();
    let mut world = WorldRuntime::new(cfg.clone(), 1).unwrap();
    if authenticated {
        world = world.with_keys(keys.clone());
    }
    let uavs = (0..cfg.uavs as u16)
        .map(|id| {
            let u = UavRuntime::new(cfg.clone(), 1, id, 1, PolicySpec::Pamts.build(&cfg, id));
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
}
