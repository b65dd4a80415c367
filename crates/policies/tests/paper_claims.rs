//! The sanity check and the paper's qualitative claims of docs/model.md §9, at the defaults,
//! 50 episodes per point.

use argus_core::{evaluate, MetricsSummary, MissionConfig};
use argus_policies::PolicySpec;

fn summary(policy: PolicySpec, f: impl FnOnce(&mut MissionConfig)) -> MetricsSummary {
    let mut cfg = MissionConfig {
        seed: 1000,
        ..MissionConfig::default()
    };
    f(&mut cfg);
    MetricsSummary::of(&evaluate(&cfg, &policy, 50).unwrap())
}

#[test]
fn random_matches_the_independent_coverage_estimate() {
    // Five independent 81-cell FOVs on 2500 cells; borders clip some FOVs, so a little less.
    let expected = 1.0 - (1.0f64 - 81.0 / 2500.0).powi(5);
    let s = summary(PolicySpec::RandomIid, |_| {});
    assert!(
        (s.eta.mean - expected).abs() < 0.025,
        "random eta {} vs {expected}",
        s.eta.mean
    );
}

#[test]
fn pamts_and_a_cmommt_track_far_better_than_random() {
    let random = summary(PolicySpec::RandomIid, |_| {}).eta.mean;
    for p in [PolicySpec::Pamts, PolicySpec::ACmommt] {
        let eta = summary(p, |_| {}).eta.mean;
        assert!(eta > 2.5 * random, "{p}: eta {eta} vs random {random}");
    }
}

#[test]
fn p_cmommt_is_fairer_and_explores_more_than_a_cmommt() {
    let a = summary(PolicySpec::ACmommt, |_| {});
    let p = summary(PolicySpec::PCmommt, |_| {});
    assert!(
        p.sigma.mean + 2.0 * p.sigma.se < a.sigma.mean,
        "sigma: p {:?} a {:?}",
        p.sigma,
        a.sigma
    );
    assert!(
        p.beta.mean > a.beta.mean,
        "beta: p {:?} a {:?}",
        p.beta,
        a.beta
    );
}

#[test]
fn the_waypoint_random_explores_most() {
    let w = summary(PolicySpec::RandomWaypoint, |_| {}).beta.mean;
    for p in PolicySpec::BASELINES {
        let b = summary(p, |_| {}).beta.mean;
        assert!(w > b, "random-waypoint beta {w} vs {p} {b}");
    }
}

#[test]
fn eta_rises_with_the_number_of_uavs() {
    for p in PolicySpec::BASELINES {
        let etas: Vec<f64> = [2, 5, 10, 20]
            .iter()
            .map(|&m| summary(p, |c| c.uavs = m).eta.mean)
            .collect();
        assert!(etas.windows(2).all(|w| w[0] < w[1]), "{p}: {etas:?}");
    }
}

#[test]
fn communication_range_does_not_change_a_or_p_cmommt() {
    for p in [PolicySpec::ACmommt, PolicySpec::PCmommt] {
        let a = summary(p, |c| c.comm_range = 0.0);
        let b = summary(p, |c| c.comm_range = 20.0);
        assert_eq!(a, b, "{p} depends on d_c");
    }
}
