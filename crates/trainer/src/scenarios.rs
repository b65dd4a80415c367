//! Training missions drawn across the evaluation's range: each update varies one swept
//! parameter of the base mission (docs/model.md §9's families: M, T, grid side, d_c), the others
//! staying at the base, as every sweep point does.

use argus_core::rng::episode_seed;
use argus_core::sweep::{figure, Figure};
use argus_core::MissionConfig;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// One swept parameter and the closed range of its values drawn in training.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Varied {
    /// Sweep key (`7`, `8`, `9`, `10`, as `argus sweep --figure`).
    pub figure: String,
    /// Smallest value drawn.
    pub lo: u32,
    /// Largest value drawn.
    pub hi: u32,
}

/// A setting of `--vary` outside its allowed range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid --vary `{given}`: {reason}")]
pub struct VariedError {
    /// The text given.
    pub given: String,
    /// What is wrong and what is accepted.
    pub reason: String,
}

impl Varied {
    /// Every family of the paper's sweeps over the range of its points: M 2-20, T 100-500,
    /// grid side 25-125, d_c 0-20.
    pub fn paper_ranges() -> Vec<Varied> {
        ["7", "8", "9", "10"]
            .iter()
            .map(|key| {
                let f = figure(key).expect("the paper's sweeps exist");
                Varied {
                    figure: f.key.to_owned(),
                    lo: f.values[0],
                    hi: f.values[f.values.len() - 1],
                }
            })
            .collect()
    }

    /// Parses `KEY=LO..HI` (for example `7=2..20`).
    pub fn parse(text: &str) -> Result<Varied, VariedError> {
        let bad = |reason: String| VariedError {
            given: text.to_owned(),
            reason,
        };
        let (key, range) = text
            .split_once('=')
            .ok_or_else(|| bad("expected KEY=LO..HI, for example 7=2..20".into()))?;
        let (lo, hi) = range
            .split_once("..")
            .ok_or_else(|| bad("expected a range LO..HI".into()))?;
        let num = |s: &str| {
            s.trim()
                .parse::<u32>()
                .map_err(|_| bad(format!("`{s}` is not a whole number")))
        };
        let v = Varied {
            figure: key.trim().to_owned(),
            lo: num(lo)?,
            hi: num(hi)?,
        };
        v.validate(&MissionConfig::default()).map_err(bad)?;
        Ok(v)
    }

    /// The sweep it varies.
    pub fn sweep(&self) -> Result<&'static Figure, String> {
        match figure(&self.figure) {
            Some(f) if f.key != "loss" => Ok(f),
            _ => Err(format!(
                "figure `{}`: must be one of 7 (uavs), 8 (steps), 9 (grid_side), 10 (comm_range)",
                self.figure
            )),
        }
    }

    /// Checks that `lo <= hi`.
    pub fn ordered(&self) -> Result<(), String> {
        if self.lo > self.hi {
            return Err(format!("lo {} must be <= hi {}", self.lo, self.hi));
        }
        Ok(())
    }

    /// Whether `mission`'s value of the swept parameter lies in `[lo, hi]`: setting it to
    /// one of those values leaves the mission as it is (false for an unknown family).
    pub fn contains(&self, mission: &MissionConfig) -> bool {
        self.sweep()
            .is_ok_and(|f| (self.lo..=self.hi).any(|v| f.configure(mission, v) == *mission))
    }

    /// Checks that the family exists, that `lo <= hi`, and that both ends give a valid
    /// mission on `base`.
    pub fn validate(&self, base: &MissionConfig) -> Result<(), String> {
        let f = self.sweep()?;
        self.ordered()?;
        for v in [self.lo, self.hi] {
            f.configure(base, v)
                .validate()
                .map_err(|e| format!("{} = {v} gives an invalid mission: {e}", f.parameter))?;
        }
        Ok(())
    }
}

/// The mission of the update that starts after `episodes_done` episodes: one family drawn
/// uniformly, then its value uniformly in `[lo, hi]`, from a stream of the trainer's seed and
/// the episode count (so that a resumed run draws the same). With no family, `base` itself.
/// Its seed is `base.seed + episodes_done`, as in a run on one mission.
pub fn draw(
    base: &MissionConfig,
    vary: &[Varied],
    trainer_seed: u64,
    episodes_done: u64,
) -> MissionConfig {
    let mut config = MissionConfig {
        seed: episode_seed(base.seed, episodes_done),
        ..base.clone()
    };
    if vary.is_empty() {
        return config;
    }
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&trainer_seed.to_le_bytes());
    key[8..16].copy_from_slice(&episodes_done.to_le_bytes());
    key[16..].copy_from_slice(b"argus-train-draw");
    let mut rng = ChaCha8Rng::from_seed(key);
    let v = &vary[rng.random_range(0..vary.len())];
    let value = rng.random_range(v.lo..=v.hi);
    v.sweep()
        .expect("validated when the trainer was made")
        .apply(&mut config, value);
    config
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_accepts_the_paper_ranges_and_names_what_is_wrong() {
        assert_eq!(
            Varied::parse("7=2..20").unwrap(),
            Varied {
                figure: "7".into(),
                lo: 2,
                hi: 20
            }
        );
        for (text, needle) in [
            ("7", "KEY=LO..HI"),
            ("7=2", "LO..HI"),
            ("7=a..3", "`a`"),
            ("7=9..3", "lo 9 must be <= hi 3"),
            ("loss=0..80", "must be one of"),
            ("11=0..3", "must be one of"),
            ("7=0..5", "uavs = 0"),
        ] {
            let e = Varied::parse(text).unwrap_err().to_string();
            assert!(e.contains(needle), "{text}: {e}");
        }
    }

    #[test]
    fn draws_are_seeded_in_range_and_vary_one_family_at_a_time() {
        let base = MissionConfig::default();
        let vary = Varied::paper_ranges();
        let mut seen = [false; 4];
        for k in 0..400 {
            let c = draw(&base, &vary, 3, k);
            assert_eq!(c, draw(&base, &vary, 3, k), "same seed, same draw");
            assert_eq!(c.seed, base.seed + k);
            let changed = [
                c.uavs != base.uavs,
                c.steps != base.steps,
                c.grid_length != base.grid_length,
                c.comm_range != base.comm_range,
            ];
            assert!(changed.iter().filter(|&&x| x).count() <= 1, "{c:?}");
            for (s, ch) in seen.iter_mut().zip(changed) {
                *s |= ch;
            }
            assert!((2..=20).contains(&c.uavs) && (100..=500).contains(&c.steps));
            assert!((25..=125).contains(&c.grid_length) && c.grid_length == c.grid_width);
            assert!((0.0..=20.0).contains(&c.comm_range));
            c.validate().unwrap();
        }
        assert!(seen.iter().all(|&s| s), "every family is drawn");
        assert_ne!(
            (0..20)
                .map(|k| draw(&base, &vary, 3, k))
                .collect::<Vec<_>>(),
            (0..20)
                .map(|k| draw(&base, &vary, 4, k))
                .collect::<Vec<_>>(),
            "the trainer's seed changes the draws"
        );
        assert_eq!(draw(&base, &[], 3, 7).seed, base.seed + 7);
    }

    #[test]
    fn a_range_contains_the_missions_whose_swept_value_lies_in_it() {
        let base = MissionConfig::default();
        let long = Varied::parse("10=15..20").unwrap();
        let many = Varied::parse("7=12..20").unwrap();
        let side = Varied::parse("9=100..125").unwrap();
        for (value, inside) in [(14, false), (15, true), (20, true), (0, false)] {
            let m = figure("10").unwrap().configure(&base, value);
            assert_eq!(long.contains(&m), inside, "d_c = {value}");
            assert!(!many.contains(&m), "d_c = {value} keeps M = {}", m.uavs);
        }
        for (value, inside) in [(11, false), (12, true), (20, true)] {
            let m = figure("7").unwrap().configure(&base, value);
            assert_eq!(many.contains(&m), inside, "M = {value}");
        }
        let m = figure("9").unwrap().configure(&base, 100);
        assert!(side.contains(&m));
        let oblong = MissionConfig {
            grid_width: 110,
            ..m.clone()
        };
        assert!(!side.contains(&oblong), "a grid side sets both sides");
        assert!(!long.contains(&MissionConfig {
            comm_range: 15.5,
            ..base
        }));
    }
}
