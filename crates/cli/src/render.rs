//! `argus render`: one episode as an animated GIF and PNG frames, from an in-process run of any
//! policy or from an MCAP recording of a distributed mission (see `argus_plots::episode`).

use anyhow::{bail, Result};
use argus_args::{Exec, PolicyArg, ScenarioArgs};
use argus_plots::episode::{self, RenderOptions};
use clap::Args;
use std::path::PathBuf;
/// Options of `argus render`.
#[derive(Args, Debug)]
pub struct RenderArgs {
    /// Policy of every UAV (a baseline or onnx:PATH).
    #[arg(long, default_value = "onnx:models/policy.onnx")]
    pub policy: PolicyArg,
    /// How an onnx: policy picks actions.
    #[arg(long, value_enum, default_value_t = Exec::Sample)]
    pub exec: Exec,
    /// The UAV whose merged cell-recency map is drawn.
    #[arg(long, default_value_t = 0)]
    pub uav: u16,
    /// Draw one GIF frame every this many steps.
    #[arg(long, default_value_t = 1)]
    pub every: u32,
    /// Also write a PNG frame every this many steps (0: none); the last step always gets one.
    #[arg(long, default_value_t = 50)]
    pub png_every: u32,
    /// Pixels per cell.
    #[arg(long, default_value_t = 10)]
    pub cell_px: u32,
    /// GIF frame delay, milliseconds.
    #[arg(long, default_value_t = 80)]
    pub frame_ms: u32,
    /// Steps over which a cell's recency fades from fresh to stale.
    #[arg(long, default_value_t = 50)]
    pub fade: u32,
    /// Draw this recording (`world_node --record`) instead of an in-process run; the mission
    /// comes from the recording, so --policy and the scenario options are not used.
    #[arg(long, value_name = "FILE.mcap")]
    pub mcap: Option<PathBuf>,
    /// Output folder: episode.gif, frame_STEP.png.
    #[arg(long, default_value = "out/render")]
    pub out: PathBuf,
    /// The mission.
    #[command(flatten)]
    pub scenario: ScenarioArgs,
}

/// Runs `argus render`.
pub fn run(args: &RenderArgs) -> Result<()> {
    for (name, v) in [
        ("--every", args.every),
        ("--cell-px", args.cell_px),
        ("--fade", args.fade),
    ] {
        if v == 0 {
            bail!("{name} = 0: must be at least 1");
        }
    }
    let focus = usize::from(args.uav);
    let (cfg, frames) = match &args.mcap {
        Some(path) => episode::frames_from_recording(path, focus)?,
        None => {
            let cfg = args.scenario.load()?;
            if u32::from(args.uav) >= cfg.uavs {
                bail!(
                    "--uav = {}: must be below the mission's number of UAVs ({})",
                    args.uav,
                    cfg.uavs
                );
            }
            let policy = args.policy.load(args.exec)?;
            policy.check(&cfg)?;
            let frames = episode::frames_in_process(&cfg, &policy, focus)?;
            (cfg, frames)
        }
    };
    let options = RenderOptions {
        focus,
        every: args.every,
        png_every: args.png_every,
        cell_px: args.cell_px,
        frame_ms: args.frame_ms,
        fade: args.fade,
        out: args.out.clone(),
    };
    let done = episode::render(&cfg, frames, &options)?;
    println!(
        "wrote {} ({} frames) and {} PNG frames in {}",
        done.gif.display(),
        done.frames,
        done.pngs.len(),
        args.out.display()
    );
    Ok(())
}
