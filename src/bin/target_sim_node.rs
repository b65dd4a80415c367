//! `target_sim_node`: see [`argus_ros::target_sim`].

use argus_ros::target_sim::{self, TargetSimArgs};
use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    argus_ros::dds::init_logging();
    match target_sim::run(TargetSimArgs::parse()) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(130),
        Err(e) => {
            eprintln!("target_sim_node: {e:#}");
            ExitCode::FAILURE
        }
    }
}
