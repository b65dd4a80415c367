//! Training throughput of the paper's policy network: one PPO-style minibatch step (forward,
//! a loss gradient at the logits, backward, Adam) in samples/s, at minibatch 64 and 1024,
//! beside the PyTorch CPU reference (`bench/pytorch_train_step.py`) run in the same process.
//!
//! `cargo bench -p argus_nn --bench training` (PyTorch from `ARGUS_TORCH_PYTHON`, default
//! `.venv-bench/bin/python`; `pip install torch` there first).

use argus_nn::{softmax, Adam, Net, Workspace, ACTIONS, IN_LEN};
use rand::{Rng, SeedableRng};
use std::process::Command;
use std::time::Instant;

/// Median of `runs` timings of `seconds` each, in ms per step.
fn rust_ms_per_step(batch: usize, seconds: f64, runs: usize) -> f64 {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let mut net = Net::init(ACTIONS, &mut rng);
    let obs: Vec<f32> = (0..batch * IN_LEN)
        .map(|_| rng.random_range(0.0..1.0))
        .collect();
    let actions: Vec<usize> = (0..batch).map(|_| rng.random_range(0..ACTIONS)).collect();
    let adv: Vec<f32> = (0..batch).map(|_| rng.random_range(-1.0..1.0)).collect();
    let mut ws = Workspace::default();
    let mut grad = Net::zeros(ACTIONS);
    let mut adam = Adam::new(ACTIONS, 5e-5);
    let mut probs = vec![0.0; batch * ACTIONS];
    let mut d = vec![0.0; batch * ACTIONS];
    let mut step = |net: &mut Net| {
        net.forward(&obs, batch, &mut ws);
        softmax(ws.output(), ACTIONS, &mut probs);
        // Unclipped surrogate gradient at the logits: -A (onehot - p) / B.
        for j in 0..batch {
            for i in 0..ACTIONS {
                let onehot = if i == actions[j] { 1.0 } else { 0.0 };
                d[j * ACTIONS + i] = -adv[j] * (onehot - probs[j * ACTIONS + i]) / batch as f32;
            }
        }
        grad.fill_zero();
        net.backward(&d, &mut ws, &mut grad);
        adam.step(net, &grad);
    };
    for _ in 0..20 {
        step(&mut net);
    }
    let mut times: Vec<f64> = (0..runs)
        .map(|_| {
            let (mut n, start) = (0, Instant::now());
            while start.elapsed().as_secs_f64() < seconds {
                step(&mut net);
                n += 1;
            }
            start.elapsed().as_secs_f64() * 1e3 / f64::from(n)
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[runs / 2]
}

fn torch_ms_per_step(python: &str, batch: usize, threads: usize, seconds: f64) -> Option<f64> {
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../bench/pytorch_train_step.py"
    );
    let out = Command::new(python)
        .args([
            script,
            "--batch",
            &batch.to_string(),
            "--threads",
            &threads.to_string(),
        ])
        .args(["--seconds", &seconds.to_string()])
        .output()
        .ok()?;
    if !out.status.success() {
        eprintln!(
            "pytorch reference failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        return None;
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let key = "\"ms_per_step\": ";
    let start = text.find(key)? + key.len();
    text[start..].split([',', '}']).next()?.trim().parse().ok()
}

fn main() {
    if std::env::args().any(|a| a == "--list" || a == "--test") {
        return; // `cargo test --benches` smoke run: nothing to list.
    }
    let python = std::env::var("ARGUS_TORCH_PYTHON").unwrap_or_else(|_| {
        concat!(env!("CARGO_MANIFEST_DIR"), "/../../.venv-bench/bin/python").to_owned()
    });
    println!(
        "batch | argus_nn 1 thread | PyTorch 1 thread | PyTorch 2 threads | ratio vs best PyTorch"
    );
    for batch in [64usize, 1024] {
        let seconds = 2.0;
        let rust = rust_ms_per_step(batch, seconds, 3);
        let t1 = torch_ms_per_step(&python, batch, 1, seconds);
        let t2 = torch_ms_per_step(&python, batch, 2, seconds);
        let sps = |ms: f64| batch as f64 / ms * 1e3;
        let fmt = |t: Option<f64>| {
            t.map_or("n/a".to_owned(), |ms| {
                format!("{ms:.2} ms ({:.0}/s)", sps(ms))
            })
        };
        let best = [t1, t2].into_iter().flatten().fold(f64::INFINITY, f64::min);
        let ratio = if best.is_finite() {
            format!("{:.2}x", best / rust)
        } else {
            "n/a".into()
        };
        println!(
            "{batch} | {rust:.2} ms ({:.0}/s) | {} | {} | {ratio}",
            sps(rust),
            fmt(t1),
            fmt(t2)
        );
    }
}
