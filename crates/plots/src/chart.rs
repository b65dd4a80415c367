//! PNG line charts with error bars (plotters, bitmap backend, ab_glyph text).

use anyhow::{anyhow, Context, Result};
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Font used when `ARGUS_FONT` is not set (Debian/Ubuntu package `fonts-dejavu-core`).
pub const DEFAULT_FONT: &str = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";

/// Line colours, distinct on white (also the UAVs' colours in episode frames).
pub(crate) const PALETTE: [RGBColor; 8] = [
    RGBColor(214, 39, 40),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
    RGBColor(140, 86, 75),
    RGBColor(0, 0, 0),
];

/// One point: x, and the mean and standard error of y.
#[derive(Clone, Copy, Debug)]
pub struct Point {
    /// x.
    pub x: f64,
    /// Mean of y.
    pub mean: f64,
    /// Standard error of y.
    pub se: f64,
}

/// A named line.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend.
    pub name: String,
    /// Points.
    pub points: Vec<Point>,
}

/// Registers the plot font once (`$ARGUS_FONT`, else [`DEFAULT_FONT`]) as `sans-serif`.
pub fn ensure_font() -> Result<()> {
    static FONT: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    FONT.get_or_init(|| load_font().map_err(|e| format!("{e:#}")))
        .as_ref()
        .map(|_| ())
        .map_err(|e| anyhow!("{e}"))
}

fn load_font() -> Result<PathBuf> {
    let path = match std::env::var_os("ARGUS_FONT") {
        Some(p) => PathBuf::from(p),
        None => PathBuf::from(DEFAULT_FONT),
    };
    let bytes = std::fs::read(&path).with_context(|| {
        format!(
            "no font for the plots at {}: install the package `fonts-dejavu-core` \
             (apt-get install fonts-dejavu-core) or set ARGUS_FONT to a .ttf file",
            path.display()
        )
    })?;
    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
    register_font("sans-serif", FontStyle::Normal, bytes)
        .map_err(|_| anyhow!("{} is not a valid TrueType/OpenType font", path.display()))?;
    Ok(path)
}

/// Draws `series` as lines with points and ±se error bars into the PNG at `path`.
pub fn line_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<()> {
    ensure_font()?;
    draw(path, title, x_label, y_label, series)
        .map_err(|e| anyhow!("cannot draw {}: {e}", path.display()))
}

fn draw(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<(), Box<dyn std::error::Error>> {
    let points = || {
        series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|p| p.mean.is_finite())
    };
    let (x_min, x_max) = points().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
        (a.min(p.x), b.max(p.x))
    });
    let (x_min, x_max) = if x_min.is_finite() {
        (x_min, x_max)
    } else {
        (0.0, 1.0)
    };
    let pad = if x_max > x_min {
        0.05 * (x_max - x_min)
    } else {
        1.0
    };
    // The y range holds 0 and every error bar, negative values included.
    let y_top = points().map(|p| p.mean + p.se.max(0.0)).fold(0.0, f64::max);
    let y_bottom = points().map(|p| p.mean - p.se.max(0.0)).fold(0.0, f64::min);
    // Head room for the legend.
    let (y_bottom, y_top) = if y_top > y_bottom {
        (y_bottom, y_top + 0.3 * (y_top - y_bottom))
    } else {
        (0.0, 1.0)
    };

    let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 26))
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d((x_min - pad)..(x_max + pad), y_bottom..y_top)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| format!("{y:.2}"))
        .label_style(("sans-serif", 16))
        .draw()?;
    for (i, s) in series.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let pts: Vec<Point> = s
            .points
            .iter()
            .copied()
            .filter(|p| p.mean.is_finite())
            .collect();
        chart
            .draw_series(LineSeries::new(
                pts.iter().map(|p| (p.x, p.mean)),
                color.stroke_width(2),
            ))?
            .label(s.name.as_str())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
        chart.draw_series(
            pts.iter()
                .map(|p| Circle::new((p.x, p.mean), 4, color.filled())),
        )?;
        chart.draw_series(
            pts.iter()
                .filter(|p| p.se.is_finite() && p.se > 0.0)
                .map(|p| {
                    ErrorBar::new_vertical(
                        p.x,
                        p.mean - p.se,
                        p.mean,
                        p.mean + p.se,
                        color.stroke_width(1),
                        10,
                    )
                }),
        )?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 16))
        .draw()?;
    root.present()?;
    Ok(())
}
