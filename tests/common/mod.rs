//! What the system tests share: the node binaries, run folders, namespaces, reports and
//! launch_scripts/mission.sh.
#![allow(dead_code)]

use argus_runtime::MissionReport;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// UAV processes in the system tests' missions.
pub const UAVS: usize = 5;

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
    mission_sh_from(&bin_dir(), name, dir, uavs, policy, script_opts, world_opts)
}

/// The nodes' Zenoh build (`scripts/test.sh` puts it in the profile folder's `zenoh/`).
pub fn zenoh_bin_dir() -> PathBuf {
    let dir = bin_dir().join("zenoh");
    assert!(
        dir.join("world_node").exists(),
        "{} holds no Zenoh build of the nodes: cargo build -p world_node -p target_sim_node -p \
         uav_node --features world_node/zenoh,target_sim_node/zenoh,uav_node/zenoh, then copy \
         the three binaries there (scripts/test.sh does)",
        dir.display()
    );
    dir
}

/// [`mission_sh`] with the node binaries of `bins`.
pub fn mission_sh_from(
    bins: &Path,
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
        .arg(bins)
        .arg("--out")
        .arg(dir)
        .args(["--netns", &netns_name(name), "--"])
        .args(world_opts)
        .output()
        .expect("launch_scripts/mission.sh runs")
}

/// Writes a fresh key folder for mission `name` with `uavs` UAVs (`world_node --write-keys`).
pub fn write_keys(dir: &Path, name: &str, uavs: usize) {
    let out = Command::new(bin("world_node"))
        .arg("--write-keys")
        .arg(dir)
        .args(["--mission", name, "--set", &format!("uavs={uavs}")])
        .output()
        .expect("world_node runs");
    assert!(
        out.status.success(),
        "world_node --write-keys: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// One mission's name and key folder.
#[derive(Clone)]
pub struct Team {
    pub mission: String,
    pub keys: PathBuf,
}

/// Processes started one by one inside a network namespace of their own: the nodes of one
/// mission (and of more, [`Swarm::team`]), each mission with a fresh key folder.
pub struct Swarm {
    pub netns: String,
    pub children: Vec<(String, Child)>,
    pub dir: PathBuf,
    pub team: Team,
}

impl Swarm {
    pub fn new(name: &str) -> Self {
        let netns = netns_name(name);
        let status = Command::new(repo().join("launch_scripts/netns.sh"))
            .args(["create", &netns])
            .status()
            .unwrap();
        assert!(
            status.success(),
            "cannot create network namespace {netns} (root and iproute2 needed)"
        );
        let dir = run_dir(name);
        let mission = format!("test-{name}");
        let keys = dir.join("keys");
        write_keys(&keys, &mission, UAVS);
        Self {
            netns,
            children: Vec::new(),
            dir,
            team: Team { mission, keys },
        }
    }

    /// Another mission in the same namespace, with its own key folder.
    pub fn team(&self, mission: &str) -> Team {
        let keys = self.dir.join(format!("keys-{mission}"));
        write_keys(&keys, mission, UAVS);
        Team {
            mission: mission.to_owned(),
            keys,
        }
    }

    /// Starts `program` as `name` in the first mission: the nodes (`world_node`,
    /// `target_sim_node`, `uav_N`) get the mission's name and their key file.
    pub fn spawn(&mut self, name: &str, program: &Path, args: &[&str]) {
        let key = match name {
            "world_node" => Some("world".to_owned()),
            "target_sim_node" => Some("target_sim".to_owned()),
            n if n.starts_with("uav_") => Some(n.to_owned()),
            _ => None,
        };
        let team = self.team.clone();
        self.spawn_for(&team, name, key.as_deref(), program, args);
    }

    /// Starts `program` with the log `name`; with `key` (`world`, `target_sim`, `uav_N`), as
    /// that node of `team`'s mission.
    pub fn spawn_for(
        &mut self,
        team: &Team,
        name: &str,
        key: Option<&str>,
        program: &Path,
        args: &[&str],
    ) {
        let log = std::fs::File::create(self.dir.join(format!("{name}.log"))).unwrap();
        let creds: Vec<String> = key.map_or_else(Vec::new, |k| {
            let file = team.keys.join(format!("{k}.key"));
            vec![
                "--mission".to_owned(),
                team.mission.clone(),
                "--key-file".to_owned(),
                file.display().to_string(),
            ]
        });
        let child = Command::new("ip")
            .args(["netns", "exec", &self.netns])
            .arg(program)
            .args(&creds)
            .args(args)
            .current_dir(repo())
            .stdout(Stdio::piped())
            .stderr(log)
            .spawn()
            .unwrap();
        self.children.push((name.to_owned(), child));
    }

    /// Starts target_sim_node and the UAVs (`uav_0`..) of the first mission, every UAV with
    /// `policy`.
    pub fn spawn_followers(&mut self, policy: &str) {
        let team = self.team.clone();
        self.spawn_followers_for(&team, "", policy);
    }

    /// [`Swarm::spawn_followers`] for `team`'s mission, their logs named with `prefix`.
    pub fn spawn_followers_for(&mut self, team: &Team, prefix: &str, policy: &str) {
        self.spawn_for(
            team,
            &format!("{prefix}target_sim_node"),
            Some("target_sim"),
            &bin("target_sim_node"),
            &[],
        );
        for i in 0..UAVS {
            self.spawn_uav_for(team, prefix, i, policy);
        }
    }

    /// Starts UAV `id` of `team`'s mission with `policy`, its log `<prefix>uav_<id>`.
    pub fn spawn_uav_for(&mut self, team: &Team, prefix: &str, id: usize, policy: &str) {
        self.spawn_for(
            team,
            &format!("{prefix}uav_{id}"),
            Some(&format!("uav_{id}")),
            &bin("uav_node"),
            &["--id", &id.to_string(), "--policy", policy],
        );
    }

    /// Waits for the process `name` (started last as a probe) and returns what it printed
    /// as JSON, after checking that it succeeded.
    pub fn probe_output(&mut self, name: &str) -> serde_json::Value {
        let at = self.children.iter().position(|(n, _)| n == name).unwrap();
        let mut probe = self.children.remove(at).1;
        let status = probe.wait().unwrap();
        let mut out = String::new();
        std::io::Read::read_to_string(probe.stdout.as_mut().unwrap(), &mut out).unwrap();
        assert!(status.success(), "{name}: {status}: {out}");
        serde_json::from_str(&out).unwrap_or_else(|e| panic!("{name} printed no JSON ({e}): {out}"))
    }

    pub fn child(&mut self, name: &str) -> &mut Child {
        &mut self.children.iter_mut().find(|(n, _)| n == name).unwrap().1
    }
}

impl Drop for Swarm {
    fn drop(&mut self) {
        for (_, c) in &mut self.children {
            let _ = c.kill();
            let _ = c.wait();
        }
        let _ = Command::new(repo().join("launch_scripts/netns.sh"))
            .args(["delete", &self.netns])
            .status();
    }
}

/// Waits until `log` has a line containing `needle`.
pub fn wait_for_line(log: &Path, needle: &str, timeout: Duration) {
    let until = Instant::now() + timeout;
    while Instant::now() < until {
        if let Ok(f) = std::fs::File::open(log) {
            if BufReader::new(f)
                .lines()
                .map_while(Result::ok)
                .any(|l| l.contains(needle))
            {
                return;
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    panic!("{} never logged {needle:?}", log.display());
}

/// No UAV missed a message.
pub fn assert_nothing_missed(c: &argus_runtime::Counters) {
    assert!(
        c.missed_actions
            .iter()
            .chain(&c.missed_tiles)
            .all(|&n| n == 0),
        "{c:?}"
    );
}
