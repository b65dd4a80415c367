//! A fixed workload for instruction-count profiling (`valgrind --tool=callgrind`): 16 episode
//! slots at the defaults, one full episode of random actions with crops every step.
use argus_core::{Action, MissionConfig, VecMission};
use rand::{Rng, SeedableRng};

fn main() {
    let envs = 16;
    let mut sim = VecMission::new(MissionConfig::default(), envs).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let n = sim.agents();
    let mut obs = vec![0.0; n * sim.obs_len()];
    let mut rewards = vec![0.0; n];
    let mut actions = vec![Action::STAY; n];
    while !sim.is_done() {
        for a in &mut actions {
            *a = Action::from_index(rng.random_range(0..9)).unwrap();
        }
        sim.step(&actions, &mut rewards);
        sim.observe(&mut obs);
    }
    println!(
        "{} agent-steps, checksum {}",
        n * 200,
        obs.iter().sum::<f32>()
    );
}
