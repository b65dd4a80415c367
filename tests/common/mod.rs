//! What the system tests share: the node binaries, run folders, namespaces, reports and
//! launch_scripts/mission.sh.
#![allow(dead_code)]

use argus_runtime::MissionReport;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::time::{Duration, Instant};

/// The longest a test waits for a process it started (a node, a probe, a launch script) to
/// end: far beyond any mission of the tests, so that a hang fails the test with a diagnosis
/// ([`wait_or_diagnose`]) instead of holding CI up to its limit.
pub const PROCESS_TIMEOUT: Duration = Duration::from_secs(420);

/// UAV processes in the system tests' missions.
pub const UAVS: usize = 5;

/// The turn of a test that must not share the two cores with the other tests of its binary
/// (real-time missions, discovery under loss, two missions in one domain): held while it runs.
pub fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    static TURN: std::sync::Mutex<()> = std::sync::Mutex::new(());
    TURN.lock().unwrap_or_else(|e| e.into_inner())
}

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
    let mut cmd = Command::new(repo().join("launch_scripts/mission.sh"));
    cmd.current_dir(repo())
        .args(["--uavs", &uavs.to_string(), "--policy", policy])
        .args(script_opts)
        .arg("--bin-dir")
        .arg(bins)
        .arg("--out")
        .arg(dir)
        .args(["--netns", &netns_name(name), "--"])
        .args(world_opts);
    output_within(&mut cmd, "launch_scripts/mission.sh")
}

/// `cmd`'s output, as [`Command::output`], waiting at most [`PROCESS_TIMEOUT`] (then as
/// [`wait_or_diagnose`]).
pub fn output_within(cmd: &mut Command, name: &str) -> Output {
    fn read_all(
        pipe: Option<impl std::io::Read + Send + 'static>,
    ) -> std::thread::JoinHandle<Vec<u8>> {
        std::thread::spawn(move || {
            let mut bytes = Vec::new();
            if let Some(mut p) = pipe {
                let _ = p.read_to_end(&mut bytes);
            }
            bytes
        })
    }
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{name} does not start: {e}"));
    let out = read_all(child.stdout.take());
    let err = read_all(child.stderr.take());
    let status = wait_or_diagnose(name, &mut child, None);
    Output {
        status,
        stdout: out.join().unwrap(),
        stderr: err.join().unwrap(),
    }
}

/// Waits for `child` (`name`) to end, at most [`PROCESS_TIMEOUT`]. Past it, records what every thread
/// of it and of its descendants is doing (gdb's backtraces where gdb is installed, else the
/// kernel's wait channels), kills them and panics with that and the tail of every log in
/// `logs`.
pub fn wait_or_diagnose(name: &str, child: &mut Child, logs: Option<&Path>) -> ExitStatus {
    let until = Instant::now() + PROCESS_TIMEOUT;
    loop {
        if let Some(status) = child.try_wait().expect("a child's status") {
            return status;
        }
        if Instant::now() >= until {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let pids = process_tree(child.id());
    let mut report = format!(
        "{name} (pid {}) did not end within {} s; processes {pids:?}\n",
        child.id(),
        PROCESS_TIMEOUT.as_secs()
    );
    for &pid in &pids {
        report.push_str(&threads_of(pid));
    }
    let _ = Command::new("kill")
        .arg("-KILL")
        .args(pids.iter().map(u32::to_string))
        .status();
    let _ = child.wait();
    if let Some(dir) = logs {
        report.push_str(&log_tails(dir, 40));
    }
    panic!("{report}");
}

/// `pid` and its descendants (from `/proc/*/stat`), parents first.
fn process_tree(pid: u32) -> Vec<u32> {
    let parents: Vec<(u32, u32)> = std::fs::read_dir("/proc")
        .into_iter()
        .flatten()
        .filter_map(|e| {
            let p: u32 = e.ok()?.file_name().to_str()?.parse().ok()?;
            let stat = std::fs::read_to_string(format!("/proc/{p}/stat")).ok()?;
            // The command name may hold spaces: the fields after its closing parenthesis.
            let ppid = stat
                .rsplit_once(')')?
                .1
                .split_whitespace()
                .nth(1)?
                .parse()
                .ok()?;
            Some((p, ppid))
        })
        .collect();
    let mut tree = vec![pid];
    let mut i = 0;
    while i < tree.len() {
        let parent = tree[i];
        tree.extend(
            parents
                .iter()
                .filter(|&&(_, pp)| pp == parent)
                .map(|&(p, _)| p),
        );
        i += 1;
    }
    tree
}

/// What the threads of `pid` are doing: gdb's backtraces, or each thread's name, state and
/// kernel wait channel where gdb is missing or fails.
fn threads_of(pid: u32) -> String {
    let cmdline = std::fs::read_to_string(format!("/proc/{pid}/cmdline"))
        .unwrap_or_default()
        .replace('\0', " ");
    let mut out = format!("--- pid {pid}: {cmdline}\n");
    let gdb = Command::new("timeout")
        .args(["60", "gdb", "-p", &pid.to_string(), "-batch", "-nx"])
        .args(["-ex", "thread apply all bt 30"])
        .stdin(Stdio::null())
        .output();
    if let Some(g) = gdb.ok().filter(|g| g.status.success()) {
        let text = String::from_utf8_lossy(&g.stdout);
        out.extend(
            text.lines()
                .filter(|l| l.starts_with('#') || l.starts_with("Thread"))
                .map(|l| format!("{l}\n")),
        );
        return out;
    }
    for task in std::fs::read_dir(format!("/proc/{pid}/task"))
        .into_iter()
        .flatten()
        .flatten()
    {
        let read = |f: &str| {
            std::fs::read_to_string(task.path().join(f))
                .unwrap_or_default()
                .trim()
                .to_owned()
        };
        let state = read("stat")
            .rsplit_once(')')
            .map_or(String::new(), |(_, r)| {
                r.split_whitespace().next().unwrap_or("").to_owned()
            });
        out.push_str(&format!(
            "thread {:?} {} state {state} wchan {}\n",
            task.file_name(),
            read("comm"),
            read("wchan")
        ));
    }
    out
}

/// The last `lines` lines of every `.log` file in `dir`.
pub fn log_tails(dir: &Path, lines: usize) -> String {
    let mut logs: Vec<PathBuf> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "log"))
        .collect();
    logs.sort();
    let mut out = String::new();
    for log in logs {
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        let all: Vec<&str> = text.lines().collect();
        out.push_str(&format!("--- {} (last {lines} lines)\n", log.display()));
        for l in &all[all.len().saturating_sub(lines)..] {
            out.push_str(l);
            out.push('\n');
        }
    }
    out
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
        let status = self.wait(name);
        let mut out = String::new();
        std::io::Read::read_to_string(self.child(name).stdout.as_mut().unwrap(), &mut out).unwrap();
        assert!(status.success(), "{name}: {status}: {out}");
        serde_json::from_str(&out).unwrap_or_else(|e| panic!("{name} printed no JSON ({e}): {out}"))
    }

    pub fn child(&mut self, name: &str) -> &mut Child {
        &mut self.children.iter_mut().find(|(n, _)| n == name).unwrap().1
    }

    /// Waits for the process `name` to end, at most [`PROCESS_TIMEOUT`]
    /// ([`wait_or_diagnose`], with the tails of the swarm's logs).
    pub fn wait(&mut self, name: &str) -> ExitStatus {
        let dir = self.dir.clone();
        wait_or_diagnose(name, self.child(name), Some(&dir))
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
