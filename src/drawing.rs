//! What every picture shares (render and report): the bundled font (DejaVu Sans, so that no
//! system font is needed), tick labels that never repeat, and the drawing error. Below both
//! `render` and `report`, so neither imports the other (issue 9).

use crate::error::{Classify, ErrorClass};
use plotters::style::FontStyle;
use std::sync::OnceLock;

/// The family name plotters draws every text with (the bundled font, once registered).
pub const FONT: &str = "sans-serif";
static FONT_BYTES: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");

/// A picture that could not be drawn or written. Runtime: the results were fine.
#[derive(Debug, thiserror::Error)]
pub enum DrawError {
    #[error("the bundled font is invalid")]
    Font,
    /// An episode that ended before its first frame.
    #[error("the episode has no frames to draw")]
    NoFrames,
    /// A plotters error (its debug text, as the pictures always reported it).
    #[error("drawing: {0}")]
    Plot(String),
    /// A file or folder of pictures could not be written or read back.
    #[error("{what}: {error}")]
    Io { what: String, error: std::io::Error },
    /// An error while drawing into `path`.
    #[error("{path}: {error}")]
    In { path: String, error: Box<DrawError> },
}

impl Classify for DrawError {
    fn class(&self) -> ErrorClass {
        ErrorClass::Runtime
    }
}

/// A plotters error as a [`DrawError`].
pub fn err<E: std::fmt::Debug>(e: E) -> DrawError {
    DrawError::Plot(format!("{e:?}"))
}

/// An I/O result as a [`DrawError::Io`], `what()` naming the operation and path.
pub fn io<T>(r: std::io::Result<T>, what: impl FnOnce() -> String) -> Result<T, DrawError> {
    r.map_err(|error| DrawError::Io { what: what(), error })
}

/// Registers the bundled font once (plotters draws all text with it).
pub fn register_font() -> Result<(), DrawError> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES).is_ok()
            && plotters::style::register_font(FONT, FontStyle::Bold, FONT_BYTES).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(DrawError::Font)
    }
}

/// Tick labels per axis (plotters' default mesh count, set explicitly so that the ticks below
/// are the ones drawn).
pub const TICKS: usize = 10;

/// The fewest decimals that print every tick of `lo..hi` (plotters' key points for `labels`
/// ticks) as a distinct label within a tenth of the tick step of its value — so neighbouring
/// ticks never print the same text (errors_box.png printed -0.1 for -0.12 and -0.08).
pub fn tick_decimals(lo: f64, hi: f64, labels: usize) -> usize {
    use plotters::coord::ranged1d::Ranged;
    use plotters::coord::types::RangedCoordf64;
    if !(lo.is_finite() && hi.is_finite() && hi > lo) {
        return 2;
    }
    let points = RangedCoordf64::from(lo..hi).key_points(labels);
    let step = points
        .windows(2)
        .map(|w| (w[1] - w[0]).abs())
        .fold(f64::INFINITY, f64::min);
    let step = if step.is_finite() { step } else { hi - lo };
    (0..10)
        .find(|&d| {
            let labels: Vec<String> = points.iter().map(|&v| tick_label(v, d)).collect();
            labels.windows(2).all(|w| w[0] != w[1])
                && points
                    .iter()
                    .zip(&labels)
                    .all(|(v, l)| l.parse::<f64>().is_ok_and(|x| (x - v).abs() <= 0.1 * step))
        })
        .unwrap_or(9)
}

/// A tick value with `decimals` decimals, never `-0.0`.
pub fn tick_label(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    if s.trim_start_matches('-').chars().all(|c| c == '0' || c == '.') {
        format!("{:.decimals$}", 0.0)
    } else {
        s
    }
}
