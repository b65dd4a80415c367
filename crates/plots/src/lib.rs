//! Pictures of Argus missions: line charts with error bars ([`chart`]), and episodes drawn
//! frame by frame as an animated GIF and PNG files ([`episode`]), from an in-process run or
//! from an MCAP recording of a distributed one.

pub mod chart;
pub mod episode;

pub use chart::{ensure_font, line_chart, Point, Series, DEFAULT_FONT};
