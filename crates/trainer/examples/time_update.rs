use argus_core::MissionConfig;
use argus_trainer::{PpoConfig, Trainer};
fn main() {
    let mut t = Trainer::new(
        MissionConfig {
            seed: 1_000_000,
            ..Default::default()
        },
        PpoConfig::default(),
    )
    .unwrap();
    for _ in 0..12 {
        let s0 = std::time::Instant::now();
        let s = t.update();
        println!("{:.3}s ret {:.2} pl {:.4} vl {:.3} kl {:.5} clip {:.3} ent {:.3} tr/s {:.0} grad/s {:.0} eta {:.3}", s0.elapsed().as_secs_f64(), s.returns[0], s.policy_loss, s.value_loss, s.approx_kl, s.clip_fraction, s.entropy, s.transitions_per_s, s.gradients_per_s, s.eta);
    }
}
