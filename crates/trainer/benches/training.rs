//! Training throughput of the paper's networks beside the PyTorch CPU reference
//! (`bench/pytorch_train_step.py`), run from the same process: samples/s of
//!
//! - one policy-net step (forward, the clipped surrogate's gradient at the logits, backward,
//!   Adam), and
//! - one PPO update of a minibatch as `argus_trainer` makes it: the policy step and the value
//!   net's step, here side by side on the two cores (`rayon::join`), there one after the other
//!   with PyTorch's own threads,
//!
//! at minibatch 64 and 1024, on the same kind of fixed minibatch (observations uniform in
//! [0, 1), actions uniform, advantages and returns standard normal, old log-probabilities
//! ln(1/9), clip 0.1, no entropy term). Every figure is the median of `RUNS` timed runs; each
//! PyTorch run is its own process, and every PyTorch configuration is tried (1 or 2 threads;
//! Adam foreach, fused or plain; eager, `torch.jit.trace` where this PyTorch has it, or
//! `torch.compile` with fused Adam), the best one reported.
//!
//! `cargo bench -p argus_trainer --bench training` (PyTorch from `ARGUS_TORCH_PYTHON`, default
//! `.venv-bench/bin/python`; `pip install torch` there first).

use argus_nn::{softmax, Adam, Net, Widths, Workspace, ACTIONS, IN_LEN};
use argus_trainer::surrogate;
use rand::{Rng, SeedableRng};
use std::process::Command;
use std::time::Instant;

const RUNS: usize = 3;
const SECONDS: f64 = 2.0;

/// One net, its optimiser, scratch buffers and a fixed minibatch.
struct Learner {
    net: Net,
    grad: Net,
    adam: Adam,
    ws: Workspace,
    out: Vec<f32>,
    d: Vec<f32>,
}

impl Learner {
    fn new(out: usize, seed: u64) -> Self {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        // The paper's widths, as the PyTorch reference has them.
        let net = Net::init(Widths::PAPER, out, &mut rng);
        Self {
            grad: net.zeros_like(),
            adam: Adam::new(&net, 5e-5),
            net,
            ws: Workspace::default(),
            out: Vec::new(),
            d: Vec::new(),
        }
    }

    /// Forward, `loss_grad` fills the gradient at the outputs, backward, Adam.
    fn step(&mut self, obs: &[f32], batch: usize, mut loss_grad: impl FnMut(&[f32], &mut [f32])) {
        self.net.forward(obs, batch, &mut self.ws);
        self.out.resize(batch * self.net.out, 0.0);
        self.d.resize(batch * self.net.out, 0.0);
        self.out.copy_from_slice(self.ws.output());
        loss_grad(&self.out, &mut self.d);
        self.grad.fill_zero();
        self.net
            .backward(obs, &self.d, &mut self.ws, &mut self.grad);
        self.adam.step(&mut self.net, &self.grad);
    }
}

/// Median of [`RUNS`] timings of [`SECONDS`] each, in ms per step, of the policy step alone
/// (`ppo = false`) or of the policy and value steps on two cores.
fn rust_ms_per_step(batch: usize, ppo: bool) -> f64 {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let obs: Vec<f32> = (0..batch * IN_LEN)
        .map(|_| rng.random_range(0.0..1.0))
        .collect();
    let actions: Vec<usize> = (0..batch).map(|_| rng.random_range(0..ACTIONS)).collect();
    // Standard normal draws (Box-Muller), as `torch.randn` gives the PyTorch reference.
    let mut normal = |n: usize| -> Vec<f32> {
        (0..n)
            .map(|_| {
                let (u, v): (f32, f32) = (rng.random_range(f32::EPSILON..1.0), rng.random());
                (-2.0 * u.ln()).sqrt() * (std::f32::consts::TAU * v).cos()
            })
            .collect()
    };
    let adv = normal(batch);
    let returns = normal(batch);
    let logp_old = -(ACTIONS as f32).ln();
    let mut policy = Learner::new(ACTIONS, 1);
    let mut value = Learner::new(1, 2);
    let mut p = vec![0.0; batch * ACTIONS];
    let mut policy_loss = |logits: &[f32], d: &mut [f32]| {
        softmax(logits, ACTIONS, &mut p);
        // The trainer's clipped surrogate (clip 0.1, no entropy term), averaged over the batch.
        for (j, (p, d)) in p
            .chunks_exact(ACTIONS)
            .zip(d.chunks_exact_mut(ACTIONS))
            .enumerate()
        {
            surrogate(p, actions[j], adv[j], logp_old, 0.1, 0.0, d);
            for d in d.iter_mut() {
                *d /= batch as f32;
            }
        }
    };
    let squared_error = |v: &[f32], d: &mut [f32]| {
        for ((d, v), r) in d.iter_mut().zip(v).zip(&returns) {
            *d = 2.0 * (v - r) / batch as f32;
        }
    };
    let mut step = || {
        if ppo {
            rayon::join(
                || policy.step(&obs, batch, &mut policy_loss),
                || value.step(&obs, batch, squared_error),
            );
        } else {
            policy.step(&obs, batch, &mut policy_loss);
        }
    };
    for _ in 0..20 {
        step();
    }
    let mut times: Vec<f64> = (0..RUNS)
        .map(|_| {
            let (mut n, start) = (0, Instant::now());
            while start.elapsed().as_secs_f64() < SECONDS {
                step();
                n += 1;
            }
            start.elapsed().as_secs_f64() * 1e3 / f64::from(n)
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[RUNS / 2]
}

/// One PyTorch process: ms per step, or `None` if PyTorch is missing or failed.
fn torch_ms_per_step(python: &str, batch: usize, nets: usize, config: &[&str]) -> Option<f64> {
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../bench/pytorch_train_step.py"
    );
    let out = Command::new(python)
        .arg(script)
        .args(["--batch", &batch.to_string(), "--nets", &nets.to_string()])
        .args(["--seconds", &SECONDS.to_string()])
        .args(config)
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

/// Every PyTorch configuration's median over [`RUNS`] processes; the best and its name. A
/// configuration this PyTorch cannot run (`torch.jit.trace` is gone from 2.16 on) is skipped;
/// `torch.compile` is tried with fused Adam only (each process compiles for tens of seconds).
fn best_torch(python: &str, batch: usize, nets: usize) -> Option<(f64, String)> {
    let mut best: Option<(f64, String)> = None;
    for threads in ["1", "2"] {
        for adam in ["fused", "foreach", "plain"] {
            for mode in ["eager", "jit", "compile"] {
                if mode == "compile" && adam != "fused" {
                    continue;
                }
                let mut config = vec!["--threads", threads, "--adam", adam];
                match mode {
                    "jit" => config.push("--jit"),
                    "compile" => config.push("--compile"),
                    _ => {}
                }
                let mut times: Vec<f64> = (0..RUNS)
                    .map_while(|_| torch_ms_per_step(python, batch, nets, &config))
                    .collect();
                let name = format!(
                    "{threads} thread(s), Adam {adam}{}",
                    match mode {
                        "jit" => ", jit.trace",
                        "compile" => ", torch.compile",
                        _ => "",
                    }
                );
                if times.len() < RUNS {
                    eprintln!(
                        "  PyTorch batch {batch}, {nets} net(s), {name}: skipped (it failed)"
                    );
                    continue;
                }
                times.sort_by(f64::total_cmp);
                let median = times[RUNS / 2];
                eprintln!("  PyTorch batch {batch}, {nets} net(s), {name}: {median:.2} ms (runs {times:.2?})");
                if best.as_ref().is_none_or(|(b, _)| median < *b) {
                    best = Some((median, name));
                }
            }
        }
    }
    best
}

fn main() {
    if std::env::args().any(|a| a == "--list" || a == "--test") {
        return; // `cargo test --benches` smoke run: nothing to list.
    }
    let python = std::env::var("ARGUS_TORCH_PYTHON").unwrap_or_else(|_| {
        concat!(env!("CARGO_MANIFEST_DIR"), "/../../.venv-bench/bin/python").to_owned()
    });
    println!(
        "what | batch | argus_nn | best PyTorch (configuration) | samples/s ratio argus / PyTorch"
    );
    for (what, nets) in [("policy step", 1), ("PPO update (policy + value)", 2)] {
        for batch in [64usize, 1024] {
            let rust = rust_ms_per_step(batch, nets == 2);
            let torch = best_torch(&python, batch, nets);
            let (t, ratio) = match &torch {
                Some((ms, name)) => (format!("{ms:.2} ms ({name})"), format!("{:.2}x", ms / rust)),
                None => ("n/a".into(), "n/a".into()),
            };
            println!(
                "{what} | {batch} | {rust:.2} ms ({:.0} samples/s) | {t} | {ratio}",
                batch as f64 / rust * 1e3
            );
        }
    }
}
