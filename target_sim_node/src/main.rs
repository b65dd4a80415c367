//! `target_sim_node`: see [`target_sim`].

mod target_sim;

use clap::Parser;
use std::process::ExitCode;
use target_sim::TargetSimArgs;

fn main() -> ExitCode {
    argus_ros::dds::init_logging();
    let outcome = target_sim::run(TargetSimArgs::parse());
    argus_ros::dds::log_resources();
    match outcome {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(130),
        Err(e) => {
            eprintln!("target_sim_node: {e:#}");
            argus_ros::dds::exit_status(&e)
        }
    }
}
