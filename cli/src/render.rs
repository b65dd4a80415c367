//! `argus render`: pictures of one episode (an in-process run of any policy): an animated GIF
//! and PNG frames showing the grid, the UAVs with their FOVs, short trails and the radio links
//! in range, the targets (red when observed, amber when not), and the recency of one UAV's
//! merged map (light: seen just now, fading to grey over `--fade` steps; dark: never seen).

use crate::plot;
use anyhow::{bail, Context, Result};
use argus_args::{Exec, PolicyArg, ScenarioArgs};
use argus_core::{Action, FovShape, Mission, MissionConfig, PolicyFactory};
use clap::Args;
use plotters::prelude::*;
use std::collections::VecDeque;
use std::path::{Path, PathBuf};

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
    /// Output folder: episode.gif, frame_STEP.png.
    #[arg(long, default_value = "out/render")]
    pub out: PathBuf,
    /// The mission.
    #[command(flatten)]
    pub scenario: ScenarioArgs,
}

/// One picture of a mission: everything drawn, read off the world and one agent.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// The step.
    pub step: u32,
    /// UAV cells, by id.
    pub uavs: Vec<(i32, i32)>,
    /// Pairs of UAVs in communication range.
    pub links: Vec<(usize, usize)>,
    /// Target positions and whether each is observed now.
    pub targets: Vec<(f64, f64, bool)>,
    /// The focus UAV's last-seen step of every cell, `[x][y]` row-major by x.
    pub recency: Vec<Option<u32>>,
    /// Running eta and beta.
    pub eta: f64,
    /// See `eta`.
    pub beta: f64,
}

impl Frame {
    /// The current state of `mission`, with `focus`'s merged map.
    pub fn of(mission: &Mission, focus: usize) -> Self {
        let world = mission.world();
        let cfg = mission.config();
        let uavs: Vec<(i32, i32)> = world.uav_cells().iter().map(|c| (c.x, c.y)).collect();
        let m = uavs.len();
        let links = (0..m)
            .flat_map(|i| (i + 1..m).map(move |j| (i, j)))
            .filter(|&(i, j)| world.in_range(i, j))
            .collect();
        let t = world.targets();
        let targets = (0..t.len())
            .map(|k| (t.x[k], t.y[k], world.observed_now()[k]))
            .collect();
        let cells = mission.agents()[focus].knowledge().cells();
        let recency = (0..cfg.grid_length as i32)
            .flat_map(|x| (0..cfg.grid_width as i32).map(move |y| (x, y)))
            .map(|(x, y)| cells.last_seen(argus_core::Cell::new(x, y)))
            .collect();
        Self {
            step: world.step(),
            uavs,
            links,
            targets,
            recency,
            eta: world.running_eta(),
            beta: world.running_beta(),
        }
    }
}

/// Colours of the UAVs (the focus UAV is drawn larger).
const UAV_COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

/// Draws `frame` (with UAV trails) onto `area`, which is `C_L * px` by `C_W * px + 24`.
pub fn draw<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    frame: &Frame,
    trails: &VecDeque<Vec<(i32, i32)>>,
    cfg: &MissionConfig,
    focus: usize,
    px: u32,
    fade: u32,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let px = px as i32;
    let (l, w) = (cfg.grid_length as i32, cfg.grid_width as i32);
    area.fill(&WHITE).map_err(draw_err)?;
    // Cell recency of the focus UAV: never seen is grey, fresh is light, stale fades to grey.
    for x in 0..l {
        for y in 0..w {
            let color = match frame.recency[(x * w + y) as usize] {
                None => RGBColor(55, 55, 65),
                Some(s) => {
                    let age = frame.step.saturating_sub(s).min(fade) as f64 / fade as f64;
                    let v = (250.0 - 110.0 * age) as u8;
                    RGBColor(v, v, (f64::from(v) * 0.9 + 25.0) as u8)
                }
            };
            let top = (w - 1 - y) * px;
            area.draw(&Rectangle::new(
                [(x * px, top), ((x + 1) * px, top + px)],
                color.filled(),
            ))
            .map_err(draw_err)?;
        }
    }
    let centre = |(x, y): (i32, i32)| (x * px + px / 2, (w - 1 - y) * px + px / 2);
    let point = |(x, y): (f64, f64)| {
        (
            (x * f64::from(px)) as i32,
            ((f64::from(w) - y) * f64::from(px)) as i32,
        )
    };
    for &(i, j) in &frame.links {
        area.draw(&PathElement::new(
            vec![centre(frame.uavs[i]), centre(frame.uavs[j])],
            RGBColor(0, 150, 136).stroke_width(2),
        ))
        .map_err(draw_err)?;
    }
    let r = (cfg.sensing_range * f64::from(px)) as i32;
    for (i, &u) in frame.uavs.iter().enumerate() {
        let color = UAV_COLORS[i % UAV_COLORS.len()];
        let trail: Vec<(i32, i32)> = trails.iter().map(|t| centre(t[i])).collect();
        area.draw(&PathElement::new(trail, color.mix(0.6).stroke_width(2)))
            .map_err(draw_err)?;
        let (cx, cy) = centre(u);
        match cfg.fov {
            FovShape::Disc => area.draw(&Circle::new((cx, cy), r, color.stroke_width(1))),
            FovShape::Square => area.draw(&Rectangle::new(
                [(cx - r, cy - r), (cx + r, cy + r)],
                color.stroke_width(1),
            )),
        }
        .map_err(draw_err)?;
        let size = if i == focus { px / 2 + 3 } else { px / 2 + 1 };
        area.draw(&Circle::new((cx, cy), size, color.filled()))
            .map_err(draw_err)?;
    }
    for &(x, y, seen) in &frame.targets {
        let p = point((x, y));
        let style = if seen {
            RGBColor(220, 0, 0).filled()
        } else {
            RGBColor(255, 190, 0).filled()
        };
        area.draw(&TriangleMarker::new(p, px / 2 + 2, style))
            .map_err(draw_err)?;
    }
    let caption = format!(
        "step {:>4}   eta {:.3}   beta {:.3}   map of UAV {focus}",
        frame.step, frame.eta, frame.beta
    );
    area.draw(&Text::new(caption, (6, w * px + 4), ("sans-serif", 16)))
        .map_err(draw_err)?;
    Ok(())
}

fn draw_err<E: std::error::Error + Send + Sync + 'static>(
    e: DrawingAreaErrorKind<E>,
) -> anyhow::Error {
    anyhow::anyhow!("drawing failed: {e}")
}

/// Runs `argus render`.
pub fn run(args: &RenderArgs) -> Result<()> {
    let cfg = args.scenario.load()?;
    if u32::from(args.uav) >= cfg.uavs {
        bail!(
            "--uav = {}: must be below the mission's number of UAVs ({})",
            args.uav,
            cfg.uavs
        );
    }
    for (name, v) in [
        ("--every", args.every),
        ("--cell-px", args.cell_px),
        ("--fade", args.fade),
    ] {
        if v == 0 {
            bail!("{name} = 0: must be at least 1");
        }
    }
    plot::ensure_font()?;
    let policy = args.policy.load(args.exec)?;
    policy.check(&cfg)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let gif = args.out.join("episode.gif");
    let written = render_episode(&cfg, &policy, args, &gif)?;
    println!(
        "wrote {} ({} frames) and {} PNG frames in {}",
        gif.display(),
        written.0,
        written.1,
        args.out.display()
    );
    Ok(())
}

/// Plays the episode exactly as `Mission::run` does and draws it; returns the GIF frames and
/// PNG files written.
fn render_episode(
    cfg: &MissionConfig,
    factory: &dyn PolicyFactory,
    args: &RenderArgs,
    gif: &Path,
) -> Result<(usize, usize)> {
    let focus = usize::from(args.uav);
    let size = (
        cfg.grid_length * args.cell_px,
        cfg.grid_width * args.cell_px + 24,
    );
    let root = BitMapBackend::gif(gif, size, args.frame_ms)
        .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", gif.display()))?
        .into_drawing_area();
    let mut mission = Mission::new(cfg.clone())?;
    let m = cfg.uavs as usize;
    let mut policies: Vec<_> = (0..m as u16).map(|i| factory.build(cfg, i)).collect();
    let mut actions = vec![Action::STAY; m];
    let mut trails: VecDeque<Vec<(i32, i32)>> = VecDeque::new();
    let (mut frames, mut pngs) = (0, 0);
    loop {
        let frame = Frame::of(&mission, focus);
        trails.push_back(frame.uavs.clone());
        if trails.len() > 12 {
            trails.pop_front();
        }
        let last = mission.is_done();
        if frame.step.is_multiple_of(args.every) || last {
            draw(&root, &frame, &trails, cfg, focus, args.cell_px, args.fade)?;
            root.present()
                .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", gif.display()))?;
            frames += 1;
        }
        if (args.png_every > 0 && frame.step.is_multiple_of(args.png_every)) || last {
            let path = args.out.join(format!("frame_{:04}.png", frame.step));
            let png = BitMapBackend::new(&path, size).into_drawing_area();
            draw(&png, &frame, &trails, cfg, focus, args.cell_px, args.fade)?;
            png.present()
                .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
            pngs += 1;
        }
        if last {
            return Ok((frames, pngs));
        }
        mission.act(&mut policies, &mut actions);
        mission.step(&actions);
    }
}
