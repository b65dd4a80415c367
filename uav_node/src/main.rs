//! `uav_node`: see [`uav`].

mod uav;

use clap::Parser;
use std::process::ExitCode;
use uav::{UavArgs, UavOutcome};

fn main() -> ExitCode {
    argus_ros::dds::init_logging();
    let outcome = uav::run(UavArgs::parse());
    argus_ros::dds::log_resources();
    match outcome {
        Ok(UavOutcome::Completed(c)) => {
            tracing::info!(
                foreign = c.foreign,
                stale = c.stale,
                forged = c.forged,
                malformed = c.malformed,
                "mission completed"
            );
            ExitCode::SUCCESS
        }
        Ok(UavOutcome::Interrupted) => ExitCode::from(130),
        Ok(UavOutcome::Checked) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("uav_node: {e:#}");
            argus_ros::dds::exit_status(&e)
        }
    }
}
