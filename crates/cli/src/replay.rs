//! `argus replay`: holds a distributed mission's report (`world_node --report`) to the
//! in-process run of the same mission without exactly the messages the world did without
//! (`argus_runtime::replay`; README, "Fault model").

use anyhow::{bail, Context as _, Result};
use argus_args::{Exec, PolicyArg};
use argus_core::MissionConfig;
use argus_runtime::{replay_with_rejoins, MissionReport};
use clap::Args;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Options of `argus replay`.
#[derive(Args, Debug)]
pub struct ReplayArgs {
    /// The world's report of the mission (`world_node --report FILE`; `report.json` in a
    /// `launch_scripts/mission.sh` run folder).
    #[arg(long, value_name = "FILE")]
    pub report: PathBuf,
    /// The policy every uav_node ran: random, random-waypoint, a-cmommt, p-cmommt, pamts, or
    /// onnx:PATH.
    #[arg(long, value_name = "NAME")]
    pub policy: PolicyArg,
    /// How the uav_nodes' onnx: policy picked its actions.
    #[arg(long, value_enum, default_value_t = Exec::Sample)]
    pub exec: Exec,
}

/// Replays the report's mission and prints whether it is the same run; an error (exit 1)
/// names the first step at which it is not.
pub fn run(args: &ReplayArgs) -> Result<()> {
    let text = std::fs::read_to_string(&args.report)
        .with_context(|| format!("cannot read the report {}", args.report.display()))?;
    let report: MissionReport = serde_json::from_str(&text)
        .with_context(|| format!("{} is not a world_node report", args.report.display()))?;
    if let Some(r) = report.rejoins.iter().find(|r| !r.first_tiles) {
        bail!(
            "UAV {}'s new process took over at step {} with tiles that were not its first (it \
             had sensed steps before, which the world did not take): the replay cannot stand for \
             that process",
            r.uav,
            r.step
        );
    }
    let policy = args.policy.load(args.exec)?;
    policy.check(&report.config)?;
    // An incomplete report (the world stopped) is held to the run of the steps it ran.
    let config = MissionConfig {
        steps: report.steps_run,
        ..report.config.clone()
    };
    let reference = replay_with_rejoins(&config, &policy, &report.misses, &report.rejoins)
        .with_context(|| format!("the mission of {}", args.report.display()))?;
    let tracks = &reference.tracks;
    if let Some(t) = report.first_step_apart(tracks) {
        let uavs = |v: Option<&Vec<argus_core::Cell>>| {
            v.map_or("no step".to_owned(), |cells| {
                cells
                    .iter()
                    .map(|c| format!("({}, {})", c.x, c.y))
                    .collect::<Vec<_>>()
                    .join(" ")
            })
        };
        bail!(
            "the run parts from its replay at step {t}: the UAVs at {} in the report, at {} in \
             the replay",
            uavs(report.tracks.get(t)),
            uavs(tracks.get(t))
        );
    }
    if report.metrics != reference.metrics {
        bail!(
            "the tracks agree but the metrics do not: {:?} in the report, {:?} in the replay",
            report.metrics,
            reference.metrics
        );
    }
    let mut kinds: BTreeMap<String, usize> = BTreeMap::new();
    for m in &report.misses {
        // As the report names them.
        let kind = serde_json::to_value(m.what)?;
        *kinds
            .entry(kind.as_str().unwrap_or("?").to_owned())
            .or_default() += 1;
    }
    let kinds = if kinds.is_empty() {
        "none".to_owned()
    } else {
        kinds
            .iter()
            .map(|(k, n)| format!("{n} {k}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    println!(
        "the same run: {} steps of {} UAVs{}, tracks and metrics equal to the in-process replay \
         without its {} missed messages ({kinds})",
        report.steps_run,
        report.config.uavs,
        if report.complete { "" } else { " (incomplete)" },
        report.misses.len()
    );
    let m = &report.metrics;
    println!("eta {:.4}  sigma {:.4}  beta {:.4}", m.eta, m.sigma, m.beta);
    Ok(())
}
