//! Mean per-UAV episode return, term by term (docs/model.md §6), of each baseline at the
//! defaults: what the paper's reward pays for.
//! `cargo run --release -p argus_policies --example reward_breakdown`
use argus_core::{Action, Mission, MissionConfig, PolicyFactory};
use argus_policies::PolicySpec;

fn main() {
    let episodes = 20;
    println!("policy | l_r1 | g_r1 | h_r1 | l_r2 | g_r2 | r3 | r4 | return (weighted) | eta");
    for p in [
        PolicySpec::Pamts,
        PolicySpec::ACmommt,
        PolicySpec::PCmommt,
        PolicySpec::RandomIid,
        PolicySpec::RandomWaypoint,
    ] {
        let mut sums = [0.0f64; 8];
        let mut eta = 0.0;
        for e in 0..episodes {
            let cfg = MissionConfig {
                seed: e,
                ..MissionConfig::default()
            };
            let mut m = Mission::new(cfg).unwrap();
            let n = m.agents().len();
            let mut policies: Vec<_> = (0..n as u16).map(|i| p.build(m.config(), i)).collect();
            let mut actions = vec![Action::STAY; n];
            while !m.is_done() {
                m.act(&mut policies, &mut actions);
                m.step(&actions);
                let w = m.config().reward;
                for r in m.rewards() {
                    let terms = [
                        r.local_tracking,
                        r.global_tracking,
                        r.history_tracking,
                        r.local_exploration,
                        r.global_exploration,
                        r.proximity,
                        r.boundary,
                        r.total(&w),
                    ];
                    for (s, t) in sums.iter_mut().zip(terms) {
                        *s += t / (n as f64 * episodes as f64);
                    }
                }
            }
            eta += m.metrics().eta / episodes as f64;
        }
        let row: Vec<String> = sums.iter().map(|s| format!("{s:.1}")).collect();
        println!("{p} | {} | {eta:.3}", row.join(" | "));
    }
}
