//! The fault plan of one process, parsed from `ARGUS_NETFAULT`.

/// Per-datagram faults: probabilities and delays.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FaultPlan {
    /// Probability that a datagram is dropped.
    pub loss: f64,
    /// Probability that a datagram is sent twice.
    pub dup: f64,
    /// Fixed delay of every datagram, milliseconds.
    pub delay_ms: f64,
    /// Uniform extra delay, milliseconds.
    pub jitter_ms: f64,
    /// Probability that a datagram is held back past later ones.
    pub reorder: f64,
    /// Seed of the draws.
    pub seed: u64,
    /// Faults only while this file exists (none: always).
    pub gate: Option<std::path::PathBuf>,
}

/// A malformed plan: the key and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{key}: {why}")]
pub struct PlanError {
    /// The key (or the whole item when it has no `=`).
    pub key: String,
    /// What is wrong.
    pub why: String,
}

impl FaultPlan {
    /// Parses `key=value` items separated by commas (`loss`, `dup`, `reorder` in [0, 1];
    /// `delay_ms`, `jitter_ms` in [0, 60000]; `seed` a u64; `gate` a path: faults only while
    /// that file exists). The empty string is no fault.
    pub fn parse(spec: &str) -> Result<Self, PlanError> {
        let mut plan = FaultPlan::default();
        for item in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let (key, value) = item.split_once('=').ok_or_else(|| PlanError {
                key: item.to_owned(),
                why: "expected key=value".to_owned(),
            })?;
            let err = |why: &str| PlanError {
                key: key.to_owned(),
                why: format!("{value:?}: {why}"),
            };
            let number = |lo: f64, hi: f64| -> Result<f64, PlanError> {
                let v: f64 = value.parse().map_err(|_| err("not a number"))?;
                if v.is_finite() && (lo..=hi).contains(&v) {
                    Ok(v)
                } else {
                    Err(err(&format!("must be in [{lo}, {hi}]")))
                }
            };
            match key {
                "loss" => plan.loss = number(0.0, 1.0)?,
                "dup" => plan.dup = number(0.0, 1.0)?,
                "reorder" => plan.reorder = number(0.0, 1.0)?,
                "delay_ms" => plan.delay_ms = number(0.0, 60_000.0)?,
                "jitter_ms" => plan.jitter_ms = number(0.0, 60_000.0)?,
                "seed" => plan.seed = value.parse().map_err(|_| err("not a u64"))?,
                "gate" if !value.is_empty() => plan.gate = Some(value.into()),
                _ => {
                    return Err(PlanError {
                        key: key.to_owned(),
                        why: "unknown key (loss, dup, delay_ms, jitter_ms, reorder, seed, gate)"
                            .to_owned(),
                    })
                }
            }
        }
        Ok(plan)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_every_key() {
        let p = FaultPlan::parse("loss=0.1, dup=0.05,delay_ms=20,jitter_ms=10,reorder=0.25,seed=7")
            .unwrap();
        assert_eq!(
            p,
            FaultPlan {
                loss: 0.1,
                dup: 0.05,
                delay_ms: 20.0,
                jitter_ms: 10.0,
                reorder: 0.25,
                seed: 7,
                gate: None,
            }
        );
        assert_eq!(FaultPlan::parse("").unwrap(), FaultPlan::default());
        let gated = FaultPlan::parse("loss=1,gate=/tmp/x").unwrap();
        assert_eq!(gated.gate.as_deref(), Some(std::path::Path::new("/tmp/x")));
    }

    #[test]
    fn refuses_what_is_out_of_range_or_unknown() {
        assert_eq!(FaultPlan::parse("loss=1.5").unwrap_err().key, "loss");
        assert_eq!(FaultPlan::parse("loss=NaN").unwrap_err().key, "loss");
        assert_eq!(FaultPlan::parse("lost=0.1").unwrap_err().key, "lost");
        assert_eq!(FaultPlan::parse("seed").unwrap_err().key, "seed");
        assert!(FaultPlan::parse("delay_ms=-1")
            .unwrap_err()
            .why
            .contains("[0, 60000]"));
    }
}
