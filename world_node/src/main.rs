//! `world_node`: see [`world`].

mod world;

use clap::Parser;
use std::process::ExitCode;
use world::{WorldArgs, WorldOutcome};

fn main() -> ExitCode {
    argus_ros::dds::init_logging();
    let outcome = world::run(WorldArgs::parse());
    argus_ros::dds::log_resources();
    match outcome {
        Ok(WorldOutcome::Completed(report)) => {
            let m = report.metrics;
            println!(
                "mission {} completed: {} steps, eta {:.4}, sigma {:.4}, beta {:.4}",
                report.mission_id, report.steps_run, m.eta, m.sigma, m.beta
            );
            let c = &report.counters;
            println!(
                "missed actions per UAV {:?}, missed tiles per UAV {:?}; refused: {} foreign, {} stale, {} malformed",
                c.missed_actions, c.missed_tiles, c.foreign, c.stale, c.malformed
            );
            ExitCode::SUCCESS
        }
        Ok(WorldOutcome::Checked | WorldOutcome::KeysWritten) => ExitCode::SUCCESS,
        Ok(WorldOutcome::Interrupted(report)) => {
            eprintln!("world_node: interrupted at step {}", report.steps_run);
            ExitCode::from(130)
        }
        Err(e) => {
            eprintln!("world_node: {e:#}");
            argus_ros::dds::exit_status(&e)
        }
    }
}
