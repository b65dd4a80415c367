//! The simulator: hand-computed tiny missions, determinism, independence from the order in
//! which UAVs are stepped, and equality of the in-process exchange and of the relayed delta
//! merge with the full-map merge.

use argus_core::relay::Relay;
use argus_core::reward::RewardTerms;
use argus_core::{
    Action, Agent, AgentView, Footprint, Grid, MapDelta, Mission, MissionConfig, Policy, Rng,
    Sensing, TargetMotion, TargetSim, TrackingCredit, World,
};
use rand::seq::IndexedRandom;
use rand::SeedableRng;
use std::sync::Arc;

/// A uniform valid move from the UAV's own stream (the core has no baselines).
struct Wander;

impl Policy for Wander {
    fn act(&mut self, view: &AgentView<'_>, rng: &mut Rng) -> Action {
        let valid: Vec<Action> = view.valid_actions().collect();
        *valid.choose(rng).unwrap()
    }
}

fn wander(_: &MissionConfig, _: u16) -> Box<dyn Policy> {
    Box::new(Wander)
}

fn small(seed: u64) -> MissionConfig {
    MissionConfig {
        grid_length: 20,
        grid_width: 16,
        uavs: 4,
        targets: 6,
        steps: 60,
        sensing_range: 3.0,
        comm_range: 7.0,
        seed,
        ..MissionConfig::default()
    }
}

#[test]
fn one_uav_on_one_cell_by_hand() {
    let cfg = MissionConfig {
        grid_length: 1,
        grid_width: 1,
        uavs: 1,
        targets: 1,
        steps: 2,
        sensing_range: 1.0,
        ..MissionConfig::default()
    };
    let mut m = Mission::new(cfg).unwrap();
    // Step 1: a move off the grid is rejected. The target sits on the UAV's cell.
    m.step(&[Action::from_index(7).unwrap()]);
    let r = m.rewards()[0];
    assert!((r.local_tracking - 0.05).abs() < 1e-12); // d_s / 20, d = 0 counts as 1
    assert_eq!(r.global_tracking, 1.0); // eta_1 - eta_0
    assert_eq!(r.history_tracking, 1.0);
    assert_eq!(r.local_exploration, 1.0); // 1 cell * (1 - 0) / (1 * 1)
    assert_eq!(r.global_exploration, 1.0);
    assert_eq!(r.proximity, 0.0);
    assert_eq!(r.boundary, -5.0);
    let w = m.config().reward;
    assert!((r.total(&w) - (0.03 + 0.2 + 0.2 + 0.7 + 0.3 - 5.0)).abs() < 1e-12);
    // Step 2: staying; nothing new to explore, eta stays 1.
    m.step(&[Action::STAY]);
    let r = m.rewards()[0];
    assert_eq!(
        (
            r.global_tracking,
            r.local_exploration,
            r.global_exploration,
            r.boundary
        ),
        (0.0, 0.0, 0.0, 0.0)
    );
    assert!((r.total(&w) - 0.23).abs() < 1e-12);
    assert!(m.is_done());
    let e = m.metrics();
    assert_eq!((e.eta, e.sigma, e.beta), (1.0, 0.0, 1.0));
}

#[test]
fn two_uavs_on_a_two_by_two_grid_by_hand() {
    let cfg = MissionConfig {
        grid_length: 2,
        grid_width: 2,
        uavs: 2,
        targets: 0,
        steps: 3,
        sensing_range: 2.0,
        comm_range: 0.0,
        ..MissionConfig::default()
    };
    let mut m = Mission::new(cfg).unwrap();
    m.step(&[Action::STAY, Action::STAY]);
    for r in m.rewards() {
        // Distance 1 or sqrt 2, both in [0.5 d_s, 0.8 d_s).
        assert_eq!(r.proximity, -0.5);
        // Each UAV sees the whole grid: 4 * (1 - 0) / (2 * 2) = 1.
        assert_eq!(r.local_exploration, 1.0);
        assert_eq!(r.local_tracking, 0.0);
    }
    // No targets: eta and sigma are 0, every cell stamped at every step.
    m.step(&[Action::STAY, Action::STAY]);
    m.step(&[Action::STAY, Action::STAY]);
    let e = m.metrics();
    assert_eq!((e.eta, e.sigma), (0.0, 0.0));
    assert!((e.beta - 1.0).abs() < 1e-12); // each cell last seen at T
}

#[test]
fn the_same_seed_gives_the_same_episode() {
    let a = Mission::run(small(5), &wander).unwrap();
    let b = Mission::run(small(5), &wander).unwrap();
    assert_eq!(a, b);
    let c = Mission::run(small(6), &wander).unwrap();
    assert_ne!(a.tracks, c.tracks);
    assert_ne!(a.metrics, c.metrics);
}

fn run_in_order(
    cfg: MissionConfig,
    order: Vec<usize>,
) -> (Vec<Vec<argus_core::Cell>>, Vec<f64>, Mission) {
    let mut m = Mission::new(cfg).unwrap();
    m.set_order(order);
    let n = m.agents().len();
    let mut policies: Vec<Box<dyn Policy>> = (0..n).map(|_| Box::new(Wander) as _).collect();
    let mut actions = vec![Action::STAY; n];
    let mut tracks = vec![];
    let mut rewards = vec![];
    while !m.is_done() {
        m.act(&mut policies, &mut actions);
        m.step(&actions);
        tracks.push(m.world().uav_cells().to_vec());
        rewards.extend(m.rewards().iter().map(|r| r.total(&m.config().reward)));
    }
    (tracks, rewards, m)
}

#[test]
fn stepping_uavs_in_another_order_changes_nothing() {
    let (t0, r0, m0) = run_in_order(small(9), vec![0, 1, 2, 3]);
    for order in [vec![3, 2, 1, 0], vec![2, 0, 3, 1]] {
        let (t, r, m) = run_in_order(small(9), order.clone());
        assert_eq!(t, t0, "tracks differ for {order:?}");
        assert_eq!(r, r0, "rewards differ for {order:?}");
        assert_eq!(m.metrics(), m0.metrics());
        for (a, b) in m.agents().iter().zip(m0.agents()) {
            assert_eq!(a.knowledge(), b.knowledge(), "maps differ for {order:?}");
        }
    }
}

#[test]
fn in_process_and_relayed_merges_equal_the_full_map_merge() {
    merges_equal_the_full_map_merge_at(0.0);
}

#[test]
fn over_a_lossy_radio_both_merges_equal_the_full_map_merge_over_the_links_that_held() {
    merges_equal_the_full_map_merge_at(0.6);
}

/// Each UAV's maps after every step, three ways: the simulator ([`Mission`], whose agents
/// merge their peers' maps directly), agents whose deltas go through a [`Relay`] as in the
/// distributed runtime (publish, accept, deliver, merge, acknowledge, end of step), and a
/// reference where every step each UAV takes the element-wise max with the full pre-merge maps
/// of its neighbours whose link held (docs/model.md §2 step 5, §3.7), with no relay and no
/// versions. All three must hold the same maps, tile and row versions included.
fn merges_equal_the_full_map_merge_at(link_loss: f64) {
    let mut two_hop = 0;
    for (seed, uavs, comm_range) in [(11, 4, 7.0), (12, 7, 9.0), (13, 6, 30.0)] {
        let cfg = MissionConfig {
            link_loss,
            uavs,
            comm_range,
            ..small(seed)
        };
        let m = uavs as usize;
        let mut mission = Mission::new(cfg.clone()).unwrap();
        let cfg = Arc::new(cfg);
        let fp = Arc::new(Footprint::of(&cfg));
        let mut world = World::new(cfg.clone(), fp.clone());
        let fresh = || -> Vec<Agent> {
            (0..m as u16)
                .map(|i| Agent::new(cfg.clone(), fp.clone(), i))
                .collect()
        };
        let (mut reference, mut relayed) = (fresh(), fresh());
        let mut relay = Relay::new(
            Grid::of(&cfg),
            m,
            cfg.targets as usize,
            cfg.sighting_window(),
        );
        let mut sensing = Sensing::default();
        let mut delta = MapDelta::default();
        let mut merge_all = |world: &World, reference: &mut Vec<Agent>, relayed: &mut [Agent]| {
            let t = world.step();
            for (i, (a, b)) in reference.iter_mut().zip(relayed.iter_mut()).enumerate() {
                world.sensing(i, &mut sensing);
                a.sense(&sensing);
                b.sense(&sensing);
                b.publish(&mut delta);
                relay.accept(&delta, t).unwrap();
            }
            let snapshot = reference.clone();
            for (r, a) in reference.iter_mut().enumerate() {
                for (s, peer) in snapshot.iter().enumerate() {
                    if world.link(r, s) {
                        peer.knowledge().delta_since(s as u16, 0, t, &mut delta);
                        a.merge(&delta).unwrap();
                    }
                }
            }
            for (r, b) in relayed.iter_mut().enumerate() {
                relay.start_receiver(r);
                for s in 0..m {
                    if world.link(r, s) {
                        relay.deliver(r, s, &mut delta);
                        b.merge(&delta).unwrap();
                    }
                }
                relay.acknowledge(r);
            }
            relay.end_step(t);
        };
        merge_all(&world, &mut reference, &mut relayed);
        let mut rng = Rng::seed_from_u64(seed);
        let (mut links, mut lost) = (0, 0);
        while !mission.is_done() {
            let actions: Vec<Action> = (0..m)
                .map(|_| *Action::all().collect::<Vec<_>>().choose(&mut rng).unwrap())
                .collect();
            mission.step(&actions);
            world.advance(&actions);
            merge_all(&world, &mut reference, &mut relayed);
            let pairs = || (0..m).flat_map(|r| (0..m).map(move |s| (r, s)));
            links += pairs().filter(|&(r, s)| world.link(r, s)).count();
            lost += pairs()
                .filter(|&(r, s)| world.in_range(r, s) && !world.link(r, s))
                .count();
            // A receiver whose peer also merged at this step, from a UAV the receiver has no
            // link with: what the peer merged must not reach it before the next step.
            two_hop += pairs()
                .filter(|&(r, s)| {
                    world.link(r, s)
                        && (0..m).any(|q| q != r && world.link(s, q) && !world.link(r, q))
                })
                .count();
            for ((a, b), c) in mission.agents().iter().zip(&reference).zip(&relayed) {
                let t = world.step();
                assert_eq!(
                    a.knowledge(),
                    b.knowledge(),
                    "in-process, seed {seed} step {t}"
                );
                assert_eq!(
                    c.knowledge(),
                    b.knowledge(),
                    "relayed, seed {seed} step {t}"
                );
            }
        }
        assert!(
            links > 20,
            "the scenario must exercise communication ({links} links)"
        );
        assert_eq!(
            lost > 0,
            link_loss > 0.0,
            "{lost} links lost at {link_loss}"
        );
    }
    assert!(two_hop > 0, "some merge must have a second hop to withhold");
}

#[test]
fn the_simulator_refuses_an_invalid_config() {
    let err = Mission::new(MissionConfig {
        crop: 4,
        ..MissionConfig::default()
    })
    .unwrap_err();
    assert_eq!(err.field, "crop");
}

#[test]
fn a_separate_target_simulation_moves_the_targets_as_the_world_does() {
    for motion in [TargetMotion::RandomHeading, TargetMotion::RandomWaypoint] {
        let cfg = MissionConfig {
            target_motion: motion,
            ..small(9)
        };
        let cfg_arc = Arc::new(cfg.clone());
        let fp = Arc::new(Footprint::of(&cfg));
        let mut inside = World::new(cfg_arc.clone(), fp.clone());
        let mut fed = World::new(cfg_arc, fp);
        let mut sim = TargetSim::new(&cfg);
        assert_eq!(sim.targets(), inside.targets());
        let moves = [Action::from_index(3).unwrap(); 4];
        for t in 1..=cfg.steps {
            inside.advance(&moves);
            sim.step();
            assert_eq!(sim.current_step(), t);
            let xy: Vec<(f64, f64)> = sim
                .targets()
                .x
                .iter()
                .copied()
                .zip(sim.targets().y.iter().copied())
                .collect();
            fed.advance_with_targets(&moves, &xy);
            assert_eq!(
                fed.target_cells(),
                inside.target_cells(),
                "{motion:?} step {t}"
            );
            assert_eq!(sim.targets().x, inside.targets().x);
        }
        assert_eq!(fed.metrics(), inside.metrics());
    }
}

/// Runs `cfg` with [`Wander`] and calls `check(mission)` after every step.
fn run_checking(cfg: MissionConfig, mut check: impl FnMut(&Mission)) -> Mission {
    let mut m = Mission::new(cfg).unwrap();
    let n = m.agents().len();
    let mut policies: Vec<Box<dyn Policy>> = (0..n).map(|_| Box::new(Wander) as _).collect();
    let mut actions = vec![Action::STAY; n];
    check(&m);
    while !m.is_done() {
        m.act(&mut policies, &mut actions);
        m.step(&actions);
        check(&m);
    }
    m
}

#[test]
fn without_communication_mu_holds_exactly_the_uavs_seen_in_the_fov_unless_switched_off() {
    let cfg = MissionConfig {
        comm_range: 0.0,
        uavs: 6,
        ..small(21)
    };
    let d_s2 = cfg.sensing_range * cfg.sensing_range;
    let mut seen = 0;
    run_checking(cfg.clone(), |m| {
        let t = m.world().step();
        let cells = m.world().uav_cells();
        for (i, a) in m.agents().iter().enumerate() {
            // Disc FOV: the other UAVs within Euclidean d_s, from the world's truth.
            let mut want: Vec<(u16, argus_core::Cell)> = (0..cells.len())
                .filter(|&j| j != i && (cells[i].dist2(cells[j]) as f64) <= d_s2)
                .map(|j| (j as u16, cells[j]))
                .collect();
            let mut got: Vec<(u16, argus_core::Cell)> = a
                .knowledge()
                .uavs()
                .live(t)
                .filter(|s| s.step == t)
                .map(|s| (s.id, s.cell))
                .collect();
            want.sort();
            got.sort();
            assert_eq!(got, want, "UAV {i} at step {t}");
            seen += want.len();
        }
    });
    assert!(seen > 10, "the UAVs must meet ({seen} sightings)");
    let off = MissionConfig {
        mu_from_fov: false,
        ..cfg
    };
    run_checking(off, |m| {
        let t = m.world().step();
        for a in m.agents() {
            assert_eq!(
                a.knowledge().uavs().live(t).count(),
                0,
                "the paper's MU at d_c = 0"
            );
        }
    });
}

#[test]
fn with_the_fov_inside_communication_range_mu_from_fov_changes_nothing() {
    // small(): d_s = 3 < d_c = 7, so every UAV in a FOV is also in range.
    let on = run_checking(small(23), |_| {});
    let off = run_checking(
        MissionConfig {
            mu_from_fov: false,
            ..small(23)
        },
        |_| {},
    );
    assert_eq!(on.metrics(), off.metrics());
    for (a, b) in on.agents().iter().zip(off.agents()) {
        assert_eq!(a.knowledge(), b.knowledge());
    }
    // With d_c below d_s the two differ.
    let near = |mu_from_fov| MissionConfig {
        comm_range: 2.0,
        mu_from_fov,
        ..small(23)
    };
    let (on, off) = (
        run_checking(near(true), |_| {}),
        run_checking(near(false), |_| {}),
    );
    assert!(on
        .agents()
        .iter()
        .zip(off.agents())
        .any(|(a, b)| a.knowledge().uavs() != b.knowledge().uavs()));
}

/// Plays `steps` steps of `config` with [`Wander`] and returns the mission.
fn wandered(config: MissionConfig, steps: u32) -> Mission {
    let mut mission = Mission::new(config).unwrap();
    let m = mission.config().uavs as usize;
    let mut policies: Vec<Box<dyn Policy>> =
        (0..m as u16).map(|i| wander(mission.config(), i)).collect();
    let mut actions = vec![Action::STAY; m];
    for _ in 0..steps {
        mission.act(&mut policies, &mut actions);
        mission.step(&actions);
    }
    mission
}

#[test]
fn the_team_view_marks_the_uav_counts_the_others_and_the_targets_and_averages_the_stamps() {
    // 42 x 42 cells on 21 x 21 pixels: each pixel holds 2 x 2 cells, so the mean of plane 2
    // is the global beta_t.
    let config = MissionConfig {
        grid_length: 42,
        grid_width: 42,
        uavs: 4,
        targets: 6,
        steps: 40,
        seed: 3,
        ..MissionConfig::default()
    };
    let mission = wandered(config, 25);
    let plane = 21 * 21;
    let mut out = vec![f32::NAN; 4 * 4 * plane];
    mission.observe_team(&mut out);
    let world = mission.world();
    for (i, o) in out.chunks_exact(4 * plane).enumerate() {
        let own = world.uav_cells()[i];
        let sum = |p: usize| o[p * plane..(p + 1) * plane].iter().sum::<f32>();
        assert_eq!(sum(0), 1.0, "one own mark");
        assert_eq!(o[(own.x / 2 * 21 + own.y / 2) as usize], 1.0);
        assert_eq!(sum(2), 3.0, "the other UAVs");
        assert_eq!(sum(3), 6.0, "every target");
        let mean = f64::from(sum(1)) / plane as f64;
        assert!((mean - world.running_beta()).abs() < 1e-5, "{mean}");
        assert!(o[plane..2 * plane]
            .iter()
            .all(|&r| (0.0..=1.0).contains(&r)));
        assert!(world.running_beta() > 0.0);
    }
    // A grid smaller than the view: a cell per pixel at most, the rest 0.
    let config = MissionConfig {
        grid_length: 9,
        grid_width: 12,
        uavs: 3,
        targets: 2,
        steps: 10,
        sensing_range: 2.0,
        seed: 4,
        ..MissionConfig::default()
    };
    let mission = wandered(config, 6);
    let mut out = vec![f32::NAN; 3 * 4 * plane];
    mission.observe_team(&mut out);
    let cells = (9 * 12) as f64;
    for o in out.chunks_exact(4 * plane) {
        let recency: f64 = o[plane..2 * plane].iter().map(|&r| f64::from(r)).sum();
        assert!((recency / cells - mission.world().running_beta()).abs() < 1e-5);
        assert_eq!(o[2 * plane..3 * plane].iter().sum::<f32>(), 2.0);
        assert_eq!(o[3 * plane..].iter().sum::<f32>(), 2.0);
    }
}

#[test]
fn tracking_credit_shares_each_targets_l_r1_or_gives_it_to_the_nearest() {
    // Crowded: 8 UAVs and 3 targets on a 12 x 12 grid, so UAVs often share a target.
    let cfg = |credit: TrackingCredit| {
        let mut c = MissionConfig {
            grid_length: 12,
            grid_width: 12,
            uavs: 8,
            targets: 3,
            steps: 80,
            sensing_range: 4.0,
            seed: 5,
            ..MissionConfig::default()
        };
        c.reward.tracking_credit = credit;
        c
    };
    let mut paper = Vec::new();
    run_checking(cfg(TrackingCredit::Each), |m| {
        paper.push(m.rewards().to_vec())
    });
    for credit in [TrackingCredit::Shared, TrackingCredit::Nearest] {
        let (mut step, mut less) = (0, 0);
        run_checking(cfg(credit), |m| {
            let w = m.world();
            let d_s = m.config().sensing_range;
            for (i, (r, p)) in m.rewards().iter().zip(&paper[step]).enumerate() {
                // Every other term (and the tracks: Wander ignores the reward) is unchanged.
                let other = RewardTerms {
                    local_tracking: p.local_tracking,
                    ..*r
                };
                assert_eq!(other, *p, "{credit:?} step {step} UAV {i}");
                let p = p.local_tracking;
                let me = w.uav_cells()[i];
                let term = |t: &argus_core::Cell| -> f64 {
                    let d = me.dist(*t);
                    let near: Vec<f64> = w.uav_cells().iter().map(|u| u.dist(*t)).collect();
                    let share = match credit {
                        TrackingCredit::Shared => near.iter().filter(|&&e| e < d_s).count(),
                        _ if near.iter().any(|&e| e < d) => return 0.0,
                        _ => near.iter().filter(|&&e| e == d).count(),
                    };
                    d_s / (20.0 * d.max(1.0) * share as f64)
                };
                let expect: f64 = if step == 0 {
                    0.0
                } else {
                    let near = w.target_cells().iter().filter(|t| me.dist(**t) < d_s);
                    near.map(term).sum::<f64>().min(1.0)
                };
                let got = r.local_tracking;
                assert!(
                    (got - expect).abs() < 1e-12,
                    "{credit:?} step {step} UAV {i}"
                );
                assert!(got <= p, "{credit:?} step {step} UAV {i}");
                less += usize::from(got < p);
            }
            step += 1;
        });
        assert!(
            less > 20,
            "{credit:?}: only {less} UAV-steps shared a target"
        );
    }
}

#[test]
fn an_episodes_returns_are_its_rewards_summed_over_the_steps_per_uav() {
    let cfg = small(3);
    let run = Mission::run(cfg.clone(), &wander).unwrap();
    let mut sum = RewardTerms::default();
    let m = run_checking(cfg, |m| {
        for r in m.rewards() {
            sum.add_scaled(r, 0.25);
        }
    });
    assert_eq!(m.metrics(), run.metrics);
    // The check before the first step sees no rewards yet (all zero).
    for ((name, a), (_, b)) in run.returns.named().iter().zip(sum.named()) {
        assert!((a - b).abs() < 1e-9, "{name}: {a} against {b}");
    }
    assert!(run.returns.local_exploration != 0.0 && run.returns.history_tracking > 0.0);
}

#[test]
fn a_fused_step_and_crop_equals_a_step_then_the_crops() {
    // Three slots over two episodes each: `step_observe` gives the rewards and observations
    // of `step` followed by `observe`, bit for bit, resets included, and so do
    // `step_observe_compact` and `observe_compact` once expanded (docs/model.md §4.1).
    let cfg = small(5);
    let k = argus_core::compact::compact_len(cfg.crop);
    let mut apart = argus_core::VecMission::new(cfg.clone(), 3).unwrap();
    let mut fused = argus_core::VecMission::new(cfg.clone(), 3).unwrap();
    let mut compact = argus_core::VecMission::new(cfg, 3).unwrap();
    let (b, n) = (apart.agents(), apart.obs_len());
    let mut rng = Rng::seed_from_u64(9);
    let (mut r1, mut r2, mut r3) = (vec![0.0; b], vec![0.0; b], vec![0.0; b]);
    let (mut o1, mut o2) = (vec![0.0; b * n], vec![f32::NAN; b * n]);
    let (mut c3, mut o3) = (vec![u16::MAX; b * k], vec![f32::NAN; b * n]);
    let expanded = |c: &[u16], o: &mut [f32], o1: &[f32]| {
        for (s, out) in c.chunks_exact(k).zip(o.chunks_exact_mut(n)) {
            argus_core::compact::expand(s, out);
        }
        o1.iter()
            .zip(o.iter())
            .all(|(a, b)| a.to_bits() == b.to_bits())
    };
    let mut steps = 0;
    for _ in 0..2 {
        apart.observe(&mut o1);
        compact.observe_compact(&mut c3);
        assert!(expanded(&c3, &mut o3, &o1), "first observations");
        while !apart.is_done() {
            let actions: Vec<Action> = (0..b)
                .map(|_| Action::from_index(rand::Rng::random_range(&mut rng, 0..9)).unwrap())
                .collect();
            apart.step(&actions, &mut r1);
            apart.observe(&mut o1);
            fused.step_observe(&actions, &mut r2, &mut o2);
            compact.step_observe_compact(&actions, &mut r3, &mut c3);
            assert_eq!(r1, r2, "rewards at step {steps}");
            assert_eq!(r1, r3, "rewards of the compact form at step {steps}");
            assert!(
                o1.iter().zip(&o2).all(|(a, b)| a.to_bits() == b.to_bits()),
                "observations at step {steps}"
            );
            assert!(
                expanded(&c3, &mut o3, &o1),
                "compact observations at step {steps}"
            );
            steps += 1;
        }
        assert!(fused.is_done() && compact.is_done());
        let resets = apart.reset();
        assert_eq!(resets, fused.reset());
        assert_eq!(resets, compact.reset());
    }
    assert!(steps > 2 && r1.iter().any(|&r| r != 0.0));
}
