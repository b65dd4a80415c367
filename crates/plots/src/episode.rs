//! Episodes drawn frame by frame: the grid, the UAVs with their FOVs, short trails and the
//! radio links in range, the targets (red when observed, amber when not), and the recency of
//! one UAV's merged map (light: seen just now, fading to grey over `fade` steps; dark: never
//! seen). Frames come from an in-process run ([`Frame::of`]) or from an MCAP recording of a
//! distributed one ([`frames_from_recording`]); both give the same frames for one seed.

use anyhow::{bail, Context, Result};
use argus_core::{Action, Cell, FovShape, Mission, MissionConfig, PolicyFactory, TargetSim};
use argus_msgs::{InboxMsg, MissionMetricsMsg, MissionSpecMsg, SensingMsg, TargetStatesMsg};
use argus_record::Recording;
use argus_runtime::UavRuntime;
use plotters::prelude::*;
use std::collections::VecDeque;
use std::path::{Path, PathBuf};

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
    /// Running eta and beta ([`argus_core::World::running_metrics`]).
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
            .map(|(x, y)| cells.last_seen(Cell::new(x, y)))
            .collect();
        let figures = world.running_metrics();
        Self {
            step: world.step(),
            uavs,
            links,
            targets,
            recency,
            eta: figures.eta,
            beta: figures.beta,
        }
    }
}

/// Colours of the UAVs (the focus UAV is drawn larger).
const UAV_COLORS: [RGBColor; 6] = [
    crate::chart::PALETTE[1],
    crate::chart::PALETTE[0],
    crate::chart::PALETTE[2],
    crate::chart::PALETTE[3],
    crate::chart::PALETTE[4],
    crate::chart::PALETTE[5],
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

/// How frames are written.
#[derive(Clone, Debug)]
pub struct RenderOptions {
    /// The UAV whose map is drawn.
    pub focus: usize,
    /// One GIF frame every this many steps.
    pub every: u32,
    /// A PNG every this many steps (0: none); the last frame always gets one.
    pub png_every: u32,
    /// Pixels per cell.
    pub cell_px: u32,
    /// GIF frame delay, milliseconds.
    pub frame_ms: u32,
    /// Steps over which a cell fades from fresh to stale.
    pub fade: u32,
    /// Output folder: `episode.gif`, `frame_STEP.png`.
    pub out: PathBuf,
}

/// What [`render`] wrote.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Rendered {
    /// The GIF.
    pub gif: PathBuf,
    /// Its frames.
    pub frames: usize,
    /// The PNG files.
    pub pngs: Vec<PathBuf>,
}

/// Draws `frames` (in step order, the last one last) as `episode.gif` and PNG frames.
pub fn render(
    cfg: &MissionConfig,
    frames: impl IntoIterator<Item = Frame>,
    o: &RenderOptions,
) -> Result<Rendered> {
    crate::ensure_font()?;
    std::fs::create_dir_all(&o.out)
        .with_context(|| format!("cannot create {}", o.out.display()))?;
    let gif = o.out.join("episode.gif");
    let size = (cfg.grid_length * o.cell_px, cfg.grid_width * o.cell_px + 24);
    let root = BitMapBackend::gif(&gif, size, o.frame_ms)
        .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", gif.display()))?
        .into_drawing_area();
    let mut trails: VecDeque<Vec<(i32, i32)>> = VecDeque::new();
    let mut out = Rendered {
        gif: gif.clone(),
        frames: 0,
        pngs: Vec::new(),
    };
    let mut frames = frames.into_iter().peekable();
    while let Some(frame) = frames.next() {
        let last = frames.peek().is_none();
        trails.push_back(frame.uavs.clone());
        if trails.len() > 12 {
            trails.pop_front();
        }
        if frame.step.is_multiple_of(o.every) || last {
            draw(&root, &frame, &trails, cfg, o.focus, o.cell_px, o.fade)?;
            root.present()
                .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", gif.display()))?;
            out.frames += 1;
        }
        if (o.png_every > 0 && frame.step.is_multiple_of(o.png_every)) || last {
            let path = o.out.join(format!("frame_{:04}.png", frame.step));
            let png = BitMapBackend::new(&path, size).into_drawing_area();
            draw(&png, &frame, &trails, cfg, o.focus, o.cell_px, o.fade)?;
            png.present()
                .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
            drop(png);
            out.pngs.push(path);
        }
    }
    Ok(out)
}

/// Every frame of an in-process episode, played exactly as `Mission::run` plays it.
pub fn frames_in_process(
    cfg: &MissionConfig,
    factory: &dyn PolicyFactory,
    focus: usize,
) -> Result<Vec<Frame>> {
    let mut mission = Mission::new(cfg.clone())?;
    let m = cfg.uavs as usize;
    let mut policies: Vec<_> = (0..m as u16).map(|i| factory.build(cfg, i)).collect();
    let mut actions = vec![Action::STAY; m];
    let mut frames = vec![Frame::of(&mission, focus)];
    while !mission.is_done() {
        mission.act(&mut policies, &mut actions);
        mission.step(&actions);
        frames.push(Frame::of(&mission, focus));
    }
    Ok(frames)
}

/// The mission and every frame of a recording (`world_node --record`): UAV cells, links and
/// observed targets from the sensing topics, target positions from `/targets/states` (step 0
/// from the mission seed, which target_sim_node does not publish), eta and beta from the
/// metrics, and `focus`'s merged map replayed from its sensing and inbox (the map depends on
/// nothing else).
pub fn frames_from_recording(path: &Path, focus: usize) -> Result<(MissionConfig, Vec<Frame>)> {
    let rec = Recording::open(path)?;
    let specs = rec.decode::<MissionSpecMsg>("/argus/mission")?;
    let Some((_, spec)) = specs.into_iter().next() else {
        bail!(
            "{}: no /argus/mission message: not an Argus recording",
            path.display()
        );
    };
    let cfg = spec.config()?;
    let m = cfg.uavs as usize;
    if focus >= m {
        bail!("--uav = {focus}: must be below the mission's number of UAVs ({m})");
    }
    let steps = cfg.steps as usize;
    let by_step = |v: Vec<(u64, SensingMsg)>| {
        let mut out: Vec<Option<SensingMsg>> = vec![None; steps + 1];
        for (_, s) in v {
            if let Some(slot) = out.get_mut(s.step as usize) {
                *slot = Some(s);
            }
        }
        out
    };
    let sensing: Vec<Vec<Option<SensingMsg>>> = (0..m)
        .map(|i| {
            rec.decode::<SensingMsg>(&format!("/uav_{i}/sensing"))
                .map(by_step)
        })
        .collect::<Result<_>>()?;
    let mut inbox: Vec<Option<InboxMsg>> = vec![None; steps + 1];
    for (_, x) in rec.decode::<InboxMsg>(&format!("/uav_{focus}/inbox"))? {
        if let Some(slot) = inbox.get_mut(x.step as usize) {
            *slot = Some(x);
        }
    }
    let mut targets: Vec<Option<TargetStatesMsg>> = vec![None; steps + 1];
    for (_, x) in rec.decode::<TargetStatesMsg>("/targets/states")? {
        if let Some(slot) = targets.get_mut(x.step as usize) {
            *slot = Some(x);
        }
    }
    let genesis = TargetSim::new(&cfg);
    targets[0] = Some(TargetStatesMsg {
        mission_id: spec.mission_id,
        step: 0,
        x: genesis.targets().x.clone(),
        y: genesis.targets().y.clone(),
        auth: Default::default(),
    });
    let mut metrics: Vec<Option<MissionMetricsMsg>> = vec![None; steps + 1];
    for (_, x) in rec.decode::<MissionMetricsMsg>("/world/metrics")? {
        if let Some(slot) = metrics.get_mut(x.step as usize) {
            *slot = Some(x);
        }
    }
    // The replayed UAV's policy never acts on the world; its maps are all that is read.
    let policy = argus_policies::PolicySpec::RandomIid.build(&cfg, focus as u16);
    let mut uav = UavRuntime::new(cfg.clone(), spec.mission_id, focus as u16, 1, policy);
    let mut frames = Vec::new();
    for t in 0..=steps {
        let row: Option<Vec<&SensingMsg>> = sensing.iter().map(|s| s[t].as_ref()).collect();
        let (Some(row), Some(tg), Some(mx)) = (row, targets[t].as_ref(), metrics[t].as_ref())
        else {
            break; // the recording ends (or a UAV was absent) here
        };
        uav.on_sensing(row[focus].clone())
            .with_context(|| format!("replaying UAV {focus} at step {t}"))?;
        if let Some(x) = inbox[t].clone() {
            uav.on_inbox(x)
                .with_context(|| format!("replaying UAV {focus}'s inbox at step {t}"))?;
        }
        let mut observed = vec![false; tg.x.len()];
        for s in &row {
            for seen in &s.targets {
                if let Some(o) = observed.get_mut(seen.id as usize) {
                    *o = true;
                }
            }
        }
        let links = (0..m)
            .flat_map(|i| row[i].uavs_in_range.iter().map(move |j| (i, j.id as usize)))
            .filter(|&(i, j)| i < j)
            .collect();
        let cells = uav.agent().knowledge().cells();
        frames.push(Frame {
            step: t as u32,
            uavs: row.iter().map(|s| (s.x, s.y)).collect(),
            links,
            targets: tg
                .x
                .iter()
                .zip(&tg.y)
                .zip(&observed)
                .map(|((&x, &y), &o)| (x, y, o))
                .collect(),
            recency: (0..cfg.grid_length as i32)
                .flat_map(|x| (0..cfg.grid_width as i32).map(move |y| Cell::new(x, y)))
                .map(|c| cells.last_seen(c))
                .collect(),
            eta: mx.eta,
            beta: mx.beta,
        });
    }
    Ok((cfg, frames))
}
