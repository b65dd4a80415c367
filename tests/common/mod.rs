//! What the system tests share: the node binaries, run folders, namespaces, reports and
//! launch_scripts/mission.sh.
#![allow(dead_code)]

use argus_runtime::MissionReport;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Where cargo put the node binaries of this build: the profile folder above this test's
/// `deps/`. They are other packages of the workspace, which `cargo test` does not build as
/// binaries: `scripts/test.sh` runs `cargo build --workspace` first.
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("the test binary's path");
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("the test binary lies in <profile>/deps")
        .to_path_buf();
    for node in ["world_node", "target_sim_node", "uav_node"] {
        assert!(
            dir.join(node).is_file(),
            "{node} is not built in {}: run scripts/test.sh, or \
             `cargo build -p world_node -p target_sim_node -p uav_node` first",
            dir.display()
        );
    }
    dir
}

pub fn bin(name: &str) -> PathBuf {
    bin_dir().join(name)
}

pub fn run_dir(name: &str) -> PathBuf {
    let dir =
        Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("swarm-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

pub fn netns_name(name: &str) -> String {
    format!("argus-t{}-{name}", std::process::id())
}

pub fn read_report(dir: &Path) -> MissionReport {
    let path = dir.join("report.json");
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("no report at {}: {e}", path.display()));
    serde_json::from_str(&text).expect("the report parses")
}

/// Runs launch_scripts/mission.sh with `uavs` UAV processes of `policy`, the run folder `dir`
/// and its own namespace, passing `script_opts` to the script (faults) and `world_opts` to
/// world_node.
pub fn mission_sh(
    name: &str,
    dir: &Path,
    uavs: usize,
    policy: &str,
    script_opts: &[&str],
    world_opts: &[&str],
) -> Output {
    Command::new(repo().join("launch_scripts/mission.sh"))
        .current_dir(repo())
        .args(["--uavs", &uavs.to_string(), "--policy", policy])
        .args(script_opts)
        .arg("--bin-dir")
        .arg(bin_dir())
        .arg("--out")
        .arg(dir)
        .args(["--netns", &netns_name(name), "--"])
        .args(world_opts)
        .output()
        .expect("launch_scripts/mission.sh runs")
}
