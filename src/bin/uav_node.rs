//! `uav_node`: see [`argus_ros::uav`].

use argus_ros::uav::{self, UavArgs, UavOutcome};
use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    argus_ros::dds::init_logging();
    match uav::run(UavArgs::parse()) {
        Ok(UavOutcome::Completed(c)) => {
            tracing::info!(
                foreign = c.foreign,
                stale = c.stale,
                malformed = c.malformed,
                "mission completed"
            );
            ExitCode::SUCCESS
        }
        Ok(UavOutcome::Interrupted(_)) => ExitCode::from(130),
        Err(e) => {
            eprintln!("uav_node: {e:#}");
            ExitCode::FAILURE
        }
    }
}
