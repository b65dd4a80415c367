//! Mission configuration from a TOML scenario file plus `--set key=value` overrides.
//!
//! Everything is merged into one [`toml::Table`] and then deserialized into
//! [`MissionConfig`], so unknown keys are rejected by serde and every value is validated once.

use anyhow::{anyhow, bail, Context, Result};
use argus_core::MissionConfig;
use clap::Args;
use std::path::PathBuf;
use toml::{Table, Value};

/// Options that define the mission configuration.
#[derive(Args, Debug, Clone, Default)]
pub struct ScenarioArgs {
    /// TOML scenario file (keys of `scenarios/default.toml`); missing keys take their defaults.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Override one key, e.g. `--set uavs=10`, `--set reward.local_tracking=0.5`,
    /// `--set fov=square`. The value is read as TOML, else as a string. Repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// The mission's seed, from which every random draw of the mission flows; overrides the
    /// scenario and `--set seed=`. (`argus eval` and `sweep` run episode i with seed + i.)
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
}

impl ScenarioArgs {
    /// The validated configuration these options describe.
    pub fn load(&self) -> Result<MissionConfig> {
        let mut table = Table::new();
        if let Some(path) = &self.scenario {
            let text = read_limited(path, MAX_SCENARIO_BYTES)?;
            // Deserializing the original text reports type errors at their line in the file.
            toml::from_str::<MissionConfig>(&text)
                .with_context(|| format!("in scenario file {}", path.display()))?;
            table = toml::from_str(&text)
                .with_context(|| format!("in scenario file {}", path.display()))?;
        }
        for assignment in &self.set {
            apply_override(&mut table, assignment)
                .with_context(|| format!("in `--set {assignment}`"))?;
        }
        let mut config = to_config(&table)?;
        if let Some(seed) = self.seed {
            config.seed = seed;
        }
        config.validate()?;
        Ok(config)
    }
}

/// The largest scenario file read (a scenario is a few hundred bytes).
pub const MAX_SCENARIO_BYTES: u64 = 1 << 20;

/// Reads the UTF-8 text of `path`, refusing more than `limit` bytes (a device such as
/// `/dev/zero` would otherwise be read until memory runs out).
fn read_limited(path: &std::path::Path, limit: u64) -> Result<String> {
    use std::io::Read as _;
    let file = std::fs::File::open(path)
        .with_context(|| format!("cannot read scenario file {}", path.display()))?;
    let mut bytes = Vec::new();
    file.take(limit + 1)
        .read_to_end(&mut bytes)
        .with_context(|| format!("cannot read scenario file {}", path.display()))?;
    if bytes.len() as u64 > limit {
        bail!(
            "scenario file {}: larger than {} bytes, the most a scenario may have",
            path.display(),
            limit
        );
    }
    String::from_utf8(bytes)
        .map_err(|_| anyhow!("scenario file {}: not UTF-8 text", path.display()))
}

/// Applies one `key=value` override to `table` and checks that the result still deserializes.
fn apply_override(table: &mut Table, assignment: &str) -> Result<()> {
    let (key, raw) = assignment
        .split_once('=')
        .ok_or_else(|| anyhow!("expected KEY=VALUE"))?;
    set_dotted(table, key.trim(), parse_value(raw.trim()))?;
    to_config(table)?;
    Ok(())
}

/// A TOML value (`10`, `0.5`, `true`, `"x"`), or the raw text as a string (`square`).
fn parse_value(raw: &str) -> Value {
    match toml::from_str::<Table>(&format!("v = {raw}")) {
        Ok(mut t) if t.len() == 1 => t.remove("v").expect("one key"),
        _ => Value::String(raw.to_owned()),
    }
}

/// Sets `a.b.c = value`, creating intermediate tables as needed.
fn set_dotted(table: &mut Table, key: &str, value: Value) -> Result<()> {
    let parts: Vec<&str> = key.split('.').map(str::trim).collect();
    if parts.iter().any(|p| p.is_empty()) {
        bail!("invalid key `{key}`");
    }
    let (last, parents) = parts.split_last().expect("split yields one part");
    let mut current = table;
    for (i, part) in parents.iter().enumerate() {
        let entry = current
            .entry(part.to_string())
            .or_insert_with(|| Value::Table(Table::new()));
        current = match entry {
            Value::Table(t) => t,
            _ => bail!("`{}` is not a table", parts[..=i].join(".")),
        };
    }
    current.insert(last.to_string(), value);
    Ok(())
}

fn to_config(table: &Table) -> Result<MissionConfig> {
    Value::Table(table.clone())
        .try_into()
        .map_err(|e: toml::de::Error| anyhow!("{}", e.message().trim_end()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(sets: &[&str]) -> Result<MissionConfig> {
        ScenarioArgs {
            set: sets.iter().map(|s| s.to_string()).collect(),
            ..Default::default()
        }
        .load()
    }

    #[test]
    fn endless_or_huge_scenario_files_are_refused() {
        let args = ScenarioArgs {
            scenario: Some("/dev/zero".into()),
            ..Default::default()
        };
        let e = format!("{:#}", args.load().unwrap_err());
        assert!(e.contains("larger than 1048576 bytes"), "{e}");
    }

    #[test]
    fn default_scenario_file_matches_the_defaults() {
        let args = ScenarioArgs {
            scenario: Some(
                concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/default.toml").into(),
            ),
            ..Default::default()
        };
        assert_eq!(args.load().unwrap(), MissionConfig::default());
    }

    #[test]
    fn overrides_parse_as_toml_or_strings() {
        let c = load(&[
            "uavs=7",
            "comm_range=12",
            "reward.local_tracking=0.5",
            "fov=square",
            "target_motion=\"random_waypoint\"",
        ])
        .unwrap();
        assert_eq!(c.uavs, 7);
        assert_eq!(c.comm_range, 12.0);
        assert_eq!(c.reward.local_tracking, 0.5);
        assert_eq!(c.reward.global_tracking, 0.2);
        assert_eq!(c.fov, argus_core::FovShape::Square);
        assert_eq!(c.target_motion, argus_core::TargetMotion::RandomWaypoint);
    }

    #[test]
    fn bad_overrides_name_the_key() {
        let msg = |sets: &[&str]| format!("{:#}", load(sets).unwrap_err());
        assert!(msg(&["foo=1"]).contains("unknown field `foo`"));
        assert!(msg(&["reward.foo=1"]).contains("unknown field `foo`"));
        assert!(msg(&["grid_length=-1"]).contains("grid_length"));
        assert!(msg(&["uavs"]).contains("KEY=VALUE"));
        assert!(msg(&["uavs=3", "uavs.x=1"]).contains("`uavs` is not a table"));
        assert!(msg(&["uavs.x=1"]).contains("--set uavs.x=1"));
        assert!(msg(&["crop=20"]).contains("`crop`"));
        assert!(msg(&["fov=hexagon"]).contains("fov"));
    }

    #[test]
    fn seed_flag_wins() {
        let args = ScenarioArgs {
            set: vec!["seed=3".into()],
            seed: Some(9),
            ..Default::default()
        };
        assert_eq!(args.load().unwrap().seed, 9);
        assert_eq!(load(&["seed=3"]).unwrap().seed, 3);
    }
}
