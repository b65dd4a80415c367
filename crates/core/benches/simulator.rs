//! Throughput of the in-process simulator (issue target: >= 1,000,000 agent-steps/s per core,
//! >= 20x a naive dense-float implementation), plus micro-benchmarks of merge and crop.
//!
//! Run: `cargo bench -p argus_core --bench simulator -- --warm-up-time 1 --measurement-time 3`.
//! After the criterion groups the bench times both simulators once more with `Instant`, in
//! alternating rounds, and prints the ratio fast / naive (skipped under `cargo test` and when
//! a filter excludes it).

use argus_core::compact::compact_len;
use argus_core::maps::{Knowledge, MapDelta, ObsParams, ALL_CELLS, TILE_CELLS};
use argus_core::{Action, Mission, MissionConfig, VecMission};
use criterion::{BatchSize, BenchmarkId, Criterion, SamplingMode, Throughput};
use rand::{Rng as _, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use std::time::{Duration, Instant};

/// Episode slots stepped together: B = ENVS * M = 320 samples at the defaults.
const ENVS: usize = 64;

/// One thing that steps B agents with random actions and writes their [B,4,21,21] crops.
trait Bench {
    /// Agents per call of [`Bench::step`].
    fn agents(&self) -> usize;
    /// One step of every agent, then the crops; resets when the episodes are done.
    fn step(&mut self);
}

/// The real simulator ([`VecMission`]) driven as the trainer drives it: each mission's
/// crops are written right after its step, as floats ([`VecMission::step_observe`]) or in
/// their compact form, as the trainer keeps them ([`VecMission::step_observe_compact`],
/// docs/model.md §4.1).
struct Fast {
    vm: VecMission,
    rng: ChaCha8Rng,
    actions: Vec<Action>,
    rewards: Vec<f32>,
    obs: Vec<f32>,
    /// Empty for the float crops.
    compact: Vec<u16>,
}

impl Fast {
    fn new(envs: usize, compact: bool) -> Self {
        let vm = VecMission::new(MissionConfig::default(), envs).expect("defaults are valid");
        let b = vm.agents();
        let mut obs = vec![0.0; b * vm.obs_len()];
        vm.observe(&mut obs);
        let compact = if compact {
            vec![0; b * compact_len(vm.config().crop)]
        } else {
            Vec::new()
        };
        Self {
            rng: ChaCha8Rng::seed_from_u64(7),
            actions: vec![Action::STAY; b],
            rewards: vec![0.0; b],
            obs,
            compact,
            vm,
        }
    }
}

impl Bench for Fast {
    fn agents(&self) -> usize {
        self.vm.agents()
    }

    fn step(&mut self) {
        for a in &mut self.actions {
            *a = Action::from_index(self.rng.random_range(0..Action::COUNT)).expect("in 0..9");
        }
        if self.compact.is_empty() {
            self.vm
                .step_observe(&self.actions, &mut self.rewards, &mut self.obs);
            black_box(&self.obs);
        } else {
            self.vm
                .step_observe_compact(&self.actions, &mut self.rewards, &mut self.compact);
            black_box(&self.compact);
        }
        if self.vm.is_done() {
            black_box(self.vm.reset());
        }
    }
}

/// A first-attempt implementation of the same world, written only for this benchmark: every
/// UAV keeps four dense `f32` planes updated by the paper's float recursion, merges by full
/// copies and element-wise max, and crops by bounds-checked reads of single cells.
mod naive {
    use super::Bench;
    use rand::{Rng as _, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::f64::consts::TAU;
    use std::hint::black_box;

    const L: i32 = 50;
    const W: i32 = 50;
    const CELLS: usize = (L * W) as usize;
    const M: usize = 5;
    const N: usize = 10;
    const T: u32 = 200;
    const D_S: f64 = 5.0;
    const D_C: f64 = 10.0;
    const T_U: f32 = 5.0;
    const T_T: f32 = 8.0;
    const CROP: i32 = 21;
    use argus_core::geometry::MOVES;

    /// The planes of one UAV's maps: MS (own cell), MC, MU, MT.
    #[derive(Clone)]
    struct Maps {
        planes: [Vec<f32>; 4],
    }

    impl Maps {
        fn new() -> Self {
            Self {
                planes: std::array::from_fn(|_| vec![0.0; CELLS]),
            }
        }

        fn get(&self, plane: usize, x: i32, y: i32) -> Option<f32> {
            if x < 0 || y < 0 || x >= L || y >= W {
                None
            } else {
                Some(self.planes[plane][(x * W + y) as usize])
            }
        }
    }

    struct Target {
        x: f64,
        y: f64,
        speed: f64,
        heading: f64,
    }

    /// One naive episode.
    struct Episode {
        t: u32,
        rng: ChaCha8Rng,
        uavs: Vec<(i32, i32)>,
        targets: Vec<Target>,
        maps: Vec<Maps>,
        global: Vec<f32>,
        rewards: Vec<f32>,
    }

    fn dist2(a: (i32, i32), b: (i32, i32)) -> f64 {
        let (dx, dy) = (f64::from(a.0 - b.0), f64::from(a.1 - b.1));
        dx * dx + dy * dy
    }

    fn target_cell(t: &Target) -> (i32, i32) {
        (
            (t.x.floor() as i32).min(L - 1),
            (t.y.floor() as i32).min(W - 1),
        )
    }

    fn reflect(p: f64, side: f64, v: &mut f64) -> f64 {
        if p < 0.0 {
            *v = -*v;
            -p
        } else if p > side {
            *v = -*v;
            2.0 * side - p
        } else {
            p
        }
    }

    impl Episode {
        fn new(seed: u64) -> Self {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut uavs: Vec<(i32, i32)> = Vec::new();
            while uavs.len() < M {
                let c = (rng.random_range(0..L), rng.random_range(0..W));
                if !uavs.contains(&c) {
                    uavs.push(c);
                }
            }
            let targets = (0..N)
                .map(|_| Target {
                    x: rng.random::<f64>() * f64::from(L),
                    y: rng.random::<f64>() * f64::from(W),
                    speed: rng.random::<f64>() * 0.5,
                    heading: rng.random::<f64>() * TAU,
                })
                .collect();
            let mut e = Self {
                t: 0,
                rng,
                uavs,
                targets,
                maps: vec![Maps::new(); M],
                global: vec![0.0; CELLS],
                rewards: vec![0.0; M],
            };
            e.sense_merge_score();
            e
        }

        fn step(&mut self, actions: &[usize]) {
            self.t += 1;
            for (u, &a) in self.uavs.iter_mut().zip(actions) {
                let (dx, dy) = MOVES[a];
                let next = (u.0 + dx, u.1 + dy);
                if next.0 >= 0 && next.1 >= 0 && next.0 < L && next.1 < W {
                    *u = next;
                }
            }
            for k in &mut self.targets {
                if self.rng.random::<f64>() < 0.05 {
                    k.heading = self.rng.random::<f64>() * TAU;
                }
                let (mut vx, mut vy) = (k.speed * k.heading.cos(), k.speed * k.heading.sin());
                k.x = reflect(k.x + vx, f64::from(L), &mut vx);
                k.y = reflect(k.y + vy, f64::from(W), &mut vy);
                k.heading = vy.atan2(vx);
            }
            // Float recursion of eqs. 9-19: MC scaled by (t-1)/t, MU and MT decayed linearly.
            let t = self.t as f32;
            for maps in &mut self.maps {
                for c in 0..CELLS {
                    maps.planes[0][c] = 0.0;
                    maps.planes[1][c] *= (t - 1.0) / t;
                    maps.planes[2][c] = (maps.planes[2][c] - 1.0 / T_U).max(0.0);
                    maps.planes[3][c] = (maps.planes[3][c] - 1.0 / T_T).max(0.0);
                }
            }
            self.sense_merge_score();
        }

        fn sense_merge_score(&mut self) {
            let r = D_S.floor() as i32;
            for i in 0..M {
                let me = self.uavs[i];
                let maps = &mut self.maps[i];
                maps.planes[0][(me.0 * W + me.1) as usize] = 1.0;
                for dx in -r..=r {
                    for dy in -r..=r {
                        let c = (me.0 + dx, me.1 + dy);
                        if c.0 >= 0 && c.1 >= 0 && c.0 < L && c.1 < W && dist2(c, me) <= D_S * D_S {
                            maps.planes[1][(c.0 * W + c.1) as usize] = 1.0;
                            self.global[(c.0 * W + c.1) as usize] = self.t as f32;
                        }
                    }
                }
                for k in &self.targets {
                    let c = target_cell(k);
                    if dist2(c, me) <= D_S * D_S {
                        maps.planes[3][(c.0 * W + c.1) as usize] = 1.0;
                    }
                }
                for (j, &c) in self.uavs.iter().enumerate() {
                    if j != i && dist2(c, me) < D_C * D_C {
                        maps.planes[2][(c.0 * W + c.1) as usize] = 1.0;
                    }
                }
            }
            // One-hop merge with the pre-merge maps of every neighbour.
            let before = self.maps.clone();
            for (i, mine) in self.maps.iter_mut().enumerate() {
                for (j, theirs) in before.iter().enumerate() {
                    if i != j && dist2(self.uavs[i], self.uavs[j]) < D_C * D_C {
                        for p in 1..4 {
                            for c in 0..CELLS {
                                let v = theirs.planes[p][c];
                                if v > mine.planes[p][c] {
                                    mine.planes[p][c] = v;
                                }
                            }
                        }
                    }
                }
            }
            // Rewards: targets near, exploration rate over the whole MC plane, history.
            for i in 0..M {
                let me = self.uavs[i];
                let near = self
                    .targets
                    .iter()
                    .filter(|k| dist2(target_cell(k), me) < D_S * D_S)
                    .count();
                let beta: f32 = self.maps[i].planes[1].iter().sum::<f32>() / CELLS as f32;
                let history: f32 = self.maps[i].planes[3].iter().sum::<f32>().min(1.0);
                self.rewards[i] = 0.6 * (near as f32 / 4.0).min(1.0) + 0.2 * history + 0.7 * beta;
            }
        }

        fn observe(&self, out: &mut [f32]) {
            let n = (CROP * CROP) as usize;
            let half = CROP / 2;
            for (i, o) in out.chunks_exact_mut(4 * n).enumerate() {
                let me = self.uavs[i];
                let maps = &self.maps[i];
                for k in 0..CROP {
                    for l in 0..CROP {
                        let (x, y) = (me.0 + k - half, me.1 + l - half);
                        let at = (k * CROP + l) as usize;
                        o[at] = maps.get(0, x, y).unwrap_or(1.0);
                        o[n + at] = maps.get(1, x, y).unwrap_or(1.0);
                        o[2 * n + at] = maps.get(2, x, y).unwrap_or(0.0);
                        o[3 * n + at] = maps.get(3, x, y).unwrap_or(0.0);
                    }
                }
            }
        }
    }

    /// `envs` naive episodes stepped one after the other.
    pub struct Naive {
        episodes: Vec<Episode>,
        next_seed: u64,
        rng: ChaCha8Rng,
        actions: Vec<usize>,
        obs: Vec<f32>,
    }

    impl Naive {
        pub fn new(envs: usize) -> Self {
            Self {
                episodes: (0..envs as u64).map(Episode::new).collect(),
                next_seed: envs as u64,
                rng: ChaCha8Rng::seed_from_u64(7),
                actions: vec![0; envs * M],
                obs: vec![0.0; envs * M * 4 * (CROP * CROP) as usize],
            }
        }
    }

    impl Bench for Naive {
        fn agents(&self) -> usize {
            self.episodes.len() * M
        }

        fn step(&mut self) {
            for a in &mut self.actions {
                *a = self.rng.random_range(0..MOVES.len());
            }
            let per = 4 * (CROP * CROP) as usize * M;
            for ((e, a), o) in self
                .episodes
                .iter_mut()
                .zip(self.actions.chunks_exact(M))
                .zip(self.obs.chunks_exact_mut(per))
            {
                e.step(a);
                black_box(&e.rewards);
                if e.t >= T {
                    *e = Episode::new(self.next_seed);
                    self.next_seed += 1;
                }
                e.observe(o);
            }
            black_box(&self.obs);
        }
    }
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a rayon pool")
}

/// Agent-steps/s of the real simulator (1 and 2 rayon threads) and of the naive reference.
fn throughput(c: &mut Criterion) {
    let mut group = c.benchmark_group("simulator");
    for (name, compact) in [
        ("vec_mission_step_observe", false),
        ("vec_mission_step_observe_compact", true),
    ] {
        let mut fast = Fast::new(ENVS, compact);
        group.throughput(Throughput::Elements(fast.agents() as u64));
        for threads in [1, 2] {
            let pool = pool(threads);
            group.bench_with_input(
                BenchmarkId::new(name, format!("{threads}_thread")),
                &threads,
                |b, _| {
                    b.iter_custom(|iters| {
                        pool.install(|| {
                            let start = Instant::now();
                            for _ in 0..iters {
                                fast.step();
                            }
                            start.elapsed()
                        })
                    })
                },
            );
        }
    }
    // A step of the naive reference takes tens of milliseconds: few flat samples.
    let mut naive = naive::Naive::new(ENVS);
    group.sample_size(10).sampling_mode(SamplingMode::Flat);
    group.bench_function(BenchmarkId::new("naive_reference", "1_thread"), |b| {
        b.iter(|| naive.step())
    });
    group.finish();

    // Where the step's time goes: stepping alone and cropping alone, single-threaded.
    let mut group = c.benchmark_group("simulator_parts");
    let pool = pool(1);
    let mut fast = Fast::new(ENVS, false);
    group.throughput(Throughput::Elements(fast.agents() as u64));
    group.bench_function("vec_mission_step_only/1_thread", |b| {
        b.iter_custom(|iters| {
            pool.install(|| {
                let mut elapsed = Duration::ZERO;
                for _ in 0..iters {
                    for a in &mut fast.actions {
                        *a = Action::from_index(fast.rng.random_range(0..Action::COUNT))
                            .expect("in 0..9");
                    }
                    let start = Instant::now();
                    fast.vm.step(&fast.actions, &mut fast.rewards);
                    elapsed += start.elapsed();
                    if fast.vm.is_done() {
                        black_box(fast.vm.reset());
                    }
                }
                elapsed
            })
        })
    });
    group.bench_function("vec_mission_observe_only/1_thread", |b| {
        b.iter(|| pool.install(|| fast.vm.observe(black_box(&mut fast.obs))))
    });
    group.finish();
}

/// A mission stepped `steps` times with random actions from a fixed seed.
fn mission_after(steps: u32) -> Mission {
    let cfg = MissionConfig::default();
    let m = cfg.uavs as usize;
    let mut mission = Mission::new(cfg).expect("defaults are valid");
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut actions = vec![Action::STAY; m];
    for _ in 0..steps {
        for a in &mut actions {
            *a = Action::from_index(rng.random_range(0..Action::COUNT)).expect("in 0..9");
        }
        mission.step(&actions);
    }
    mission
}

/// `Knowledge::merge` of a typical neighbour delta and of a full map, and one UAV's crop.
fn maps(c: &mut Criterion) {
    // A sender's maps at step 100 and its tiles changed during the last 3 steps.
    let before = mission_after(97);
    let since = before.agents()[1].knowledge().version();
    let now = mission_after(100);
    let t = now.world().step();
    let sender: &Knowledge = now.agents()[1].knowledge();
    let receiver: &Knowledge = now.agents()[0].knowledge();
    let mut typical = MapDelta::default();
    sender.delta_since(1, since, t, &mut typical);
    // Every tile of the 50x50 map (7 x 7 tiles), including those never observed.
    let layout = sender.layout();
    let mut full = MapDelta {
        from: 1,
        step: t,
        version: sender.version(),
        uav_sightings: typical.uav_sightings.clone(),
        target_sightings: typical.target_sightings.clone(),
        ..MapDelta::default()
    };
    let mut tile = [0u16; TILE_CELLS];
    for id in 0..layout.count() {
        layout.gather(id, sender.cells().raw(), &mut tile);
        full.push_tile(id as u32, ALL_CELLS, &tile);
    }
    assert_eq!(full.tile_ids.len(), layout.count());
    println!(
        "merge deltas: typical {} tiles, {} sightings; full {} tiles",
        typical.tile_ids.len(),
        typical.uav_sightings.len() + typical.target_sightings.len(),
        full.tile_ids.len()
    );

    let mut group = c.benchmark_group("maps");
    for (name, delta) in [
        ("merge_typical_delta", &typical),
        ("merge_full_50x50", &full),
    ] {
        group.bench_function(name, |b| {
            b.iter_batched_ref(
                || receiver.clone(),
                |k| {
                    k.merge(black_box(delta), t)
                        .expect("a delta of the same mission")
                },
                BatchSize::SmallInput,
            )
        });
    }
    let cfg = now.config();
    let p = ObsParams::of(cfg);
    let centre = now.world().uav_cells()[0];
    let mut out = vec![0.0f32; 4 * (cfg.crop * cfg.crop) as usize];
    group.bench_function("write_observation_one_uav", |b| {
        b.iter(|| receiver.write_observation(0, black_box(centre), t, p, black_box(&mut out)))
    });
    // The crop reaching 20 cells at the same size (view_reach = 20: 41 x 41 cells).
    let wide = ObsParams { reach: 20, ..p };
    group.bench_function("write_observation_one_uav_reach_20", |b| {
        b.iter(|| receiver.write_observation(0, black_box(centre), t, wide, black_box(&mut out)))
    });
    group.finish();
}

/// Agent-steps/s of `bench`, stepped for at least `at_least`.
fn rate(bench: &mut dyn Bench, at_least: Duration) -> f64 {
    bench.step();
    let start = Instant::now();
    let mut steps = 0u64;
    while start.elapsed() < at_least {
        bench.step();
        steps += 1;
    }
    (steps * bench.agents() as u64) as f64 / start.elapsed().as_secs_f64()
}

/// Rounds of [`ratio`]: each times the three in turn for [`SLICE`], so that a slow phase of a
/// shared machine weighs on all three alike instead of on whichever ran during it.
const ROUNDS: usize = 10;

/// How long each of the three runs in a round of [`ratio`].
const SLICE: Duration = Duration::from_millis(300);

/// Prints fast / naive, both single-threaded, timed with `Instant`, the fast simulator writing
/// compact crops (as the trainer does) and float crops: at [`ENVS`] episode slots (a batched
/// rollout, whose maps and crops outgrow a 1-2 MiB L2 cache), and at 8 and 1 (the trainer's
/// rollouts step `--envs` missions, 1 by default). The three alternate in [`ROUNDS`] rounds;
/// each ratio is the median of the rounds' ratios, with their range.
fn ratio() {
    let pool = pool(1);
    for envs in [ENVS, 8, 1] {
        let (mut compact, mut float) = (Fast::new(envs, true), Fast::new(envs, false));
        let mut naive = naive::Naive::new(envs);
        let (mut c, mut f, mut n) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..ROUNDS {
            c.push(pool.install(|| rate(&mut compact, SLICE)));
            f.push(pool.install(|| rate(&mut float, SLICE)));
            n.push(rate(&mut naive, SLICE));
        }
        let over_naive =
            |fast: &[f64]| -> Vec<f64> { fast.iter().zip(&n).map(|(a, b)| a / b).collect() };
        let (rc, rf) = (spread(&over_naive(&c)), spread(&over_naive(&f)));
        println!(
            "ratio (1 thread, Instant, {ROUNDS} rounds of the three in turn, {} ms each, {envs} episode slots): \
             compact {:.0} agent-steps/s, {:.1}x naive (rounds {:.1}-{:.1}x); float {:.0}, {:.1}x ({:.1}-{:.1}x); naive {:.0}",
            SLICE.as_millis(),
            spread(&c).1,
            rc.1,
            rc.0,
            rc.2,
            spread(&f).1,
            rf.1,
            rf.0,
            rf.2,
            spread(&n).1,
        );
    }
}

/// The least, median and largest of `values` (not empty).
fn spread(values: &[f64]) -> (f64, f64, f64) {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    (v[0], v[v.len() / 2], v[v.len() - 1])
}

/// Whether the command line runs the benchmarks (not `cargo test`, `--test` or `--list`) with no
/// filter, or with one that `name` matches.
fn selected(name: &str) -> bool {
    const VALUED: [&str; 16] = [
        "--warm-up-time",
        "--measurement-time",
        "--sample-size",
        "--noise-threshold",
        "--confidence-level",
        "--significance-level",
        "--nresamples",
        "--save-baseline",
        "--baseline",
        "--baseline-lenient",
        "--load-baseline",
        "--profile-time",
        "--output-format",
        "--color",
        "--format",
        "--plotting-backend",
    ];
    let args: Vec<String> = std::env::args().skip(1).collect();
    if !args.iter().any(|a| a == "--bench") || args.iter().any(|a| a == "--list" || a == "--test") {
        return false;
    }
    let mut filters = Vec::new();
    let mut i = 0;
    while i < args.len() {
        let a = &args[i];
        if VALUED.contains(&a.as_str()) || a == "-c" {
            i += 1;
        } else if !a.starts_with('-') {
            filters.push(a.as_str());
        }
        i += 1;
    }
    filters.is_empty() || filters.iter().any(|f| name.contains(f))
}

criterion::criterion_group!(benches, throughput, maps);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    if selected("ratio") {
        ratio();
    }
}
