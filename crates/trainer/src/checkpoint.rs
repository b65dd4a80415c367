//! Checkpoints: both nets and their Adam moments as safetensors, the rest of the trainer's
//! state (configs, episode count, Adam steps, the trainer's random stream, the value targets'
//! statistics) as JSON metadata in the same file. Resuming from one continues exactly as if
//! the run had not stopped.

use crate::{PpoConfig, ReturnStats, TrainError, Trainer, Varied};
use argus_core::MissionConfig;
use argus_nn::{tensor_shapes, Net, Widths, ACTIONS};
use rand_chacha::ChaCha8Rng;
use safetensors::tensor::{Dtype, TensorView};
use safetensors::SafeTensors;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::Path;

#[derive(Serialize, Deserialize)]
struct State {
    mission: MissionConfig,
    /// Absent in checkpoints from before training across ranges.
    #[serde(default)]
    vary: Vec<Varied>,
    ppo: PpoConfig,
    episodes_done: u64,
    policy_adam_steps: u32,
    value_adam_steps: u32,
    rng: ChaCha8Rng,
    /// The value targets' statistics (absent in checkpoints from before value normalisation).
    #[serde(default)]
    value_stats: ReturnStats,
}

const STATE_KEY: &str = "argus_trainer_state";

fn err(path: &Path, message: impl ToString) -> TrainError {
    TrainError::Checkpoint {
        path: path.display().to_string(),
        message: message.to_string(),
    }
}

fn bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// The tensors of a net under `prefix.`, as (name, shape, little-endian bytes).
fn named(prefix: &str, net: &Net) -> Vec<(String, Vec<usize>, Vec<u8>)> {
    tensor_shapes(net.widths, net.out)
        .into_iter()
        .zip(net.tensors())
        .map(|((name, shape), t)| (format!("{prefix}.{name}"), shape, bytes(t)))
        .collect()
}

fn read_net(
    st: &SafeTensors<'_>,
    prefix: &str,
    (widths, out): (Widths, usize),
    path: &Path,
) -> Result<Net, TrainError> {
    let mut net = Net::zeros(widths, out);
    for ((name, shape), t) in tensor_shapes(widths, out)
        .into_iter()
        .zip(net.tensors_mut())
    {
        let key = format!("{prefix}.{name}");
        let view = st
            .tensor(&key)
            .map_err(|e| err(path, format!("{key}: {e}")))?;
        if view.dtype() != Dtype::F32 || view.shape() != shape.as_slice() {
            return Err(err(
                path,
                format!(
                    "{key}: expected f32 {shape:?}, found {:?} {:?}",
                    view.dtype(),
                    view.shape()
                ),
            ));
        }
        for (dst, src) in t.iter_mut().zip(view.data().chunks_exact(4)) {
            *dst = f32::from_le_bytes(src.try_into().expect("4 bytes"));
        }
    }
    Ok(net)
}

impl Trainer {
    /// Writes a checkpoint (between updates).
    pub fn save(&self, path: &Path) -> Result<(), TrainError> {
        let (pm, pv) = self.policy_opt.moments();
        let (vm, vv) = self.value_opt.moments();
        let mut tensors = Vec::new();
        for (prefix, net) in [
            ("policy", &self.policy),
            ("value", &self.value),
            ("policy_adam_m", pm),
            ("policy_adam_v", pv),
            ("value_adam_m", vm),
            ("value_adam_v", vv),
        ] {
            tensors.extend(named(prefix, net));
        }
        if let Some(anchor) = &self.anchor {
            tensors.extend(named("anchor", anchor));
        }
        let state = State {
            mission: self.mission.clone(),
            vary: self.vary.clone(),
            ppo: self.ppo.clone(),
            episodes_done: self.episodes_done,
            policy_adam_steps: self.policy_opt.t,
            value_adam_steps: self.value_opt.t,
            rng: self.rng.clone(),
            value_stats: self.value_stats,
        };
        let meta = HashMap::from([(
            STATE_KEY.to_owned(),
            serde_json::to_string(&state).map_err(|e| err(path, e))?,
        )]);
        let views = tensors
            .iter()
            .map(|(n, s, b)| Ok((n.clone(), TensorView::new(Dtype::F32, s.clone(), b)?)))
            .collect::<Result<Vec<_>, safetensors::SafeTensorError>>()
            .map_err(|e| err(path, e))?;
        let tmp = path.with_extension("tmp");
        safetensors::serialize_to_file(views, Some(meta), &tmp).map_err(|e| err(path, e))?;
        std::fs::rename(&tmp, path).map_err(|e| err(path, e))
    }

    /// Restores a trainer from a checkpoint. `ppo_episodes` may extend the schedule; every
    /// other setting comes from the checkpoint.
    pub fn resume(path: &Path, ppo_episodes: Option<u64>) -> Result<Self, TrainError> {
        let data = std::fs::read(path).map_err(|e| err(path, e))?;
        let st = SafeTensors::deserialize(&data).map_err(|e| err(path, e))?;
        let state = read_state(&data, path)?;
        let mut ppo = state.ppo;
        if let Some(n) = ppo_episodes {
            ppo.episodes = n;
        }
        let (policy, value) = ((ppo.widths, ACTIONS), (ppo.widths, 1));
        let mut t = Trainer::with_ranges(state.mission.clone(), state.vary, ppo)?;
        t.policy = read_net(&st, "policy", policy, path)?;
        t.value = read_net(&st, "value", value, path)?;
        t.policy_opt.restore(
            read_net(&st, "policy_adam_m", policy, path)?,
            read_net(&st, "policy_adam_v", policy, path)?,
            state.policy_adam_steps,
        );
        t.value_opt.restore(
            read_net(&st, "value_adam_m", value, path)?,
            read_net(&st, "value_adam_v", value, path)?,
            state.value_adam_steps,
        );
        // Anchoring's policy, once PPO's first update has set it.
        if t.ppo.anchor_weight > 0.0 && state.episodes_done > 0 {
            t.anchor = Some(read_net(&st, "anchor", policy, path)?);
        }
        t.rng = state.rng;
        t.value_stats = state.value_stats;
        t.episodes_done = state.episodes_done;
        // Episode k of the run uses mission seed `seed + k`, and the update's draw.
        t.sim = t.episodes_sim(state.episodes_done);
        Ok(t)
    }

    /// Starts this (fresh) trainer's nets from the policy and value weights of the checkpoint
    /// at `path` (a warm start; its optimiser state, settings and progress are not taken).
    pub fn start_from(&mut self, path: &Path) -> Result<(), TrainError> {
        let data = std::fs::read(path).map_err(|e| err(path, e))?;
        let st = SafeTensors::deserialize(&data).map_err(|e| err(path, e))?;
        let state = read_state(&data, path)?;
        self.same_view(state.mission.view_reach(), path)?;
        if state.ppo.critic != self.ppo.critic {
            return Err(err(
                path,
                format!(
                    "its value net is the `{}` critic's, this run's is `{}`: pass --critic {}, \
                     or start from the policy alone (its .onnx export)",
                    state.ppo.critic.name(),
                    self.ppo.critic.name(),
                    state.ppo.critic.name()
                ),
            ));
        }
        if state.ppo.value_norm != self.ppo.value_norm {
            let name = |on: bool| if on { "standardised" } else { "raw" };
            return Err(err(
                path,
                format!(
                    "its value net was trained on {} targets, this run's on {}: {} --value-norm, \
                     or start from the policy alone (its .onnx export)",
                    name(state.ppo.value_norm),
                    name(self.ppo.value_norm),
                    if state.ppo.value_norm {
                        "pass"
                    } else {
                        "leave out"
                    }
                ),
            ));
        }
        self.same_widths(state.ppo.widths, path)?;
        let widths = self.ppo.widths;
        self.policy = read_net(&st, "policy", (widths, ACTIONS), path)?;
        self.value = read_net(&st, "value", (widths, 1), path)?;
        self.value_stats = state.value_stats;
        Ok(())
    }

    /// Starts this (fresh) trainer's policy from `net`, read from `source` (a shipped
    /// policy's ONNX file) and trained on crops reaching `view_reach` cells; the value net
    /// keeps its fresh weights. Refused unless `net` has one output per action and this
    /// run's crops reach as far.
    pub fn start_policy_from(
        &mut self,
        net: Net,
        view_reach: u32,
        source: &Path,
    ) -> Result<(), TrainError> {
        self.same_view(view_reach, source)?;
        self.same_widths(net.widths, source)?;
        if net.out != ACTIONS {
            return Err(err(
                source,
                format!(
                    "a policy net has {ACTIONS} outputs, this one has {}",
                    net.out
                ),
            ));
        }
        self.policy = net;
        Ok(())
    }

    /// Refuses weights from `source`, of `widths`, unless this run's nets have them.
    fn same_widths(&self, widths: Widths, source: &Path) -> Result<(), TrainError> {
        let ours = self.ppo.widths;
        if widths == ours {
            return Ok(());
        }
        Err(err(
            source,
            format!(
                "its nets have {widths}, this run's {ours}: pass --conv-channels {} --hidden {}",
                widths.conv_channels, widths.hidden
            ),
        ))
    }

    /// Refuses weights from `source`, trained on crops reaching `view_reach` cells, unless
    /// this run's crops reach as far (the same pixels then mean the same cells).
    fn same_view(&self, view_reach: u32, source: &Path) -> Result<(), TrainError> {
        let ours = self.mission.view_reach();
        if view_reach == ours {
            return Ok(());
        }
        Err(err(
            source,
            format!(
                "trained on crops reaching {view_reach} cells (view_reach), this run's reach \
                 {ours}: set view_reach = {view_reach}"
            ),
        ))
    }
}

/// The widths of the nets of the checkpoint at `path`.
pub fn checkpoint_widths(path: &Path) -> Result<Widths, TrainError> {
    let data = std::fs::read(path).map_err(|e| err(path, e))?;
    Ok(read_state(&data, path)?.ppo.widths)
}

/// The trainer state in the metadata of the checkpoint `data` (read from `path`).
fn read_state(data: &[u8], path: &Path) -> Result<State, TrainError> {
    let (_, header) = SafeTensors::read_metadata(data).map_err(|e| err(path, e))?;
    let json = header
        .metadata()
        .as_ref()
        .and_then(|m| m.get(STATE_KEY))
        .ok_or_else(|| err(path, "not an Argus trainer checkpoint (no state)"))?;
    serde_json::from_str(json).map_err(|e| err(path, e))
}
