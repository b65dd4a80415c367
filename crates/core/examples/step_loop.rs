//! A fixed workload for profiling: by default 16 episode slots at the defaults, one full
//! episode of random actions with crops every step, for `valgrind --tool=callgrind` (the
//! checksums of the last crops, the last compact samples and all rewards show that a change
//! kept them).
//!
//! `step_loop ENVS EPISODES [crops|fused|compact|scratch|none]` runs other slot counts and longer, on
//! one thread, and prints agent-steps/s: `crops` writes every sample's crop into the batch
//! buffer once every mission has stepped, `fused` right after each mission's step
//! (`VecMission::step_observe`), `compact` the same in the compact form the trainer keeps
//! (`VecMission::step_observe_compact`, docs/model.md §4.1), `scratch` writes each mission's crops
//! into one small buffer reused by every mission (the crops' work without the batch buffer's
//! cache traffic), `none` only steps. The differences split a step's time between the
//! simulator, the crop and the batch buffer (BENCHMARKS.md).
use argus_core::{Action, MissionConfig, VecMission};
use rand::{Rng, SeedableRng};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let count = |i: usize, name: &str, default: usize| match args.get(i) {
        None => default,
        Some(a) => a.parse().ok().filter(|&n| n > 0).unwrap_or_else(|| {
            eprintln!("{name} must be a whole number of at least 1, not {a:?}");
            std::process::exit(2)
        }),
    };
    let envs = count(0, "ENVS", 16);
    let episodes = count(1, "EPISODES", 1);
    let mode = args.get(2).map_or("crops", String::as_str);
    if !["crops", "fused", "compact", "scratch", "none"].contains(&mode) {
        eprintln!("the mode must be crops, fused, compact, scratch or none, not {mode:?}");
        std::process::exit(2);
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a thread pool");
    pool.install(|| {
        let mut sim = VecMission::new(MissionConfig::default(), envs).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let n = sim.agents();
        let per_mission = sim.obs_len() * sim.config().uavs as usize;
        let mut obs = vec![0.0; n * sim.obs_len()];
        let mut scratch = vec![0.0; per_mission];
        let mut compact = vec![0u16; n * argus_core::compact::compact_len(sim.config().crop)];
        let mut rewards = vec![0.0; n];
        let mut actions = vec![Action::STAY; n];
        let mut reward_sum = 0.0f64;
        let start = Instant::now();
        for episode in 0..episodes {
            if episode > 0 {
                sim.reset();
            }
            while !sim.is_done() {
                for a in &mut actions {
                    *a = Action::from_index(rng.random_range(0..9)).unwrap();
                }
                match mode {
                    "fused" => sim.step_observe(&actions, &mut rewards, &mut obs),
                    "compact" => sim.step_observe_compact(&actions, &mut rewards, &mut compact),
                    "crops" => {
                        sim.step(&actions, &mut rewards);
                        sim.observe(&mut obs);
                    }
                    "scratch" => {
                        sim.step(&actions, &mut rewards);
                        for m in sim.missions() {
                            m.observe(&mut scratch);
                        }
                    }
                    _ => sim.step(&actions, &mut rewards),
                }
                std::hint::black_box((&obs, &scratch, &compact));
                reward_sum += rewards.iter().map(|&r| f64::from(r)).sum::<f64>();
            }
        }
        let steps = n * sim.config().steps as usize * episodes;
        println!(
            "{steps} agent-steps ({envs} slots, {mode}), {:.0} agent-steps/s, checksum {} {} {reward_sum}",
            steps as f64 / start.elapsed().as_secs_f64(),
            obs.iter().sum::<f32>(),
            compact.iter().map(|&v| u64::from(v)).sum::<u64>(),
        );
    });
}
