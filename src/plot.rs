//! Plot output: PNG or SVG figures of cutbench results, drawn with `plotters`.
//!
//! Five figure kinds are drawn:
//!
//! * [`line_chart`]: one chart of lines with markers, a legend and axis labels
//!   (training curves, metrics against a swept parameter, optionally on a log y axis);
//! * [`line_chart_grid`]: a grid of such charts (small multiples) under one title;
//! * [`scatter`]: a 2-D scatter with one colour per group (PCA of latent spaces,
//!   e.g. "free" against "cutting");
//! * [`time_series_grid`]: time-series panels (rows = channels such as position,
//!   velocity, torque; columns = joints), each overlaying several traces
//!   ("real", "synthetic"), with optional shaded time spans (e.g. where a cutting flag is 1);
//! * [`bar_chart`]: a grouped bar chart (categories on x, one bar per series in each
//!   category, e.g. F1 per task with one bar per model).
//!
//! The format follows the extension of the target path: `.png` (bitmap) or `.svg`
//! (vector), case-insensitive. Any other extension is an error.
//!
//! Behaviour common to every function:
//!
//! * Non-finite values (NaN, ±inf) and finite values beyond ±1e300 are skipped, never
//!   drawn; a line is broken (a gap is left) where such a point sits. On a log axis,
//!   values below 1e-300 (including zero and negatives) are skipped as well.
//! * A figure without a single drawable value returns [`PlotError::Empty`] and writes nothing.
//! * Constant data gets a padded axis range, so an axis never has zero width.
//! * Every failure is a [`PlotError::Draw`] naming the target path; nothing panics.
//! * The figure is first written to a hidden temporary file beside the target,
//!   `.<file name>.tmp.<ext>` (for `plots/loss.png`: `plots/.loss.png.tmp.png`), and then
//!   renamed onto the target, so an interrupted run never leaves a half-written plot
//!   under the target name. The parent directory must exist (it is not created).
//! * Output is deterministic: the same input gives byte-identical files. Colours come
//!   from a fixed 10-colour palette (matplotlib's "tab10"), assigned in order.
//! * Single charts are 900×600 pixels; grids are 400×300 pixels per panel plus a header
//!   with the title (and a shared legend).
//!
//! Text is drawn with the DejaVu Sans font embedded in the binary (registered with
//! plotters once, on first use).

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::ranged1d::{KeyPointHint, NoDefaultFormatting, Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{FontDesc, FontStyle, FontTransform};

// ---------------------------------------------------------------------------------------
// Public types
// ---------------------------------------------------------------------------------------

/// Why a plot could not be written.
#[derive(thiserror::Error, Debug)]
pub enum PlotError {
    /// Drawing or writing the file failed (unsupported extension, missing or unwritable
    /// directory, a plotters error, ...).
    #[error("cannot draw {path}: {message}")]
    Draw {
        /// The target path of the plot.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// The input holds no drawable value (everything empty or non-finite); no file is written.
    #[error("nothing to plot in {path}: {what}")]
    Empty {
        /// The target path of the plot.
        path: PathBuf,
        /// Which part of the input was empty.
        what: String,
    },
}

/// One named line of a [`LineChart`]: `(x, y)` points, drawn in the given order.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Series {
    /// Legend label (an empty name gets no legend entry).
    pub name: String,
    /// The points, drawn in this order (not sorted); non-finite points leave a gap.
    pub points: Vec<(f64, f64)>,
    /// Error bars `(x, low, high)` in the series' colour (e.g. a 95 % interval); empty = none.
    /// Non-finite bars are skipped; with a fixed y range they are clipped to it.
    #[serde(default)]
    pub errors: Vec<(f64, f64, f64)>,
}

/// A chart of lines with markers.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct LineChart {
    /// Title drawn above the chart (empty: none).
    pub title: String,
    /// Label of the x axis.
    pub x_label: String,
    /// Label of the y axis.
    pub y_label: String,
    /// The lines; colours follow the series order.
    pub series: Vec<Series>,
    /// Logarithmic y axis (base 10); non-positive y values are skipped.
    pub log_y: bool,
    /// Fixed y range `(low, high)` instead of the automatic one. Lines are clipped to it and
    /// markers outside it are not drawn. Ignored when not finite (or not positive with
    /// `log_y`); the bounds may come in either order; equal bounds are padded.
    pub y_range: Option<(f64, f64)>,
}

/// One group (one colour) of a [`scatter`] plot.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct ScatterGroup {
    /// Legend label (an empty name gets no legend entry).
    pub name: String,
    /// The `(x, y)` points; non-finite points are skipped.
    pub points: Vec<(f64, f64)>,
}

/// One trace of a [`Panel`]: values against time.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Trace {
    /// Legend label, e.g. "real" or "synthetic". When the grid holds at most 10 distinct
    /// names, traces with the same name get the same colour in every panel.
    pub name: String,
    /// Sample times in seconds.
    pub t_s: Vec<f64>,
    /// Sample values; paired with `t_s` index by index (the longer one is cut to the shorter).
    pub values: Vec<f64>,
}

/// One panel of a [`time_series_grid`], e.g. the torque of joint 3.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Panel {
    /// Title drawn above the panel, e.g. "joint 3".
    pub title: String,
    /// Label of the y axis, e.g. "torque [N m]".
    pub y_label: String,
    /// The overlaid traces.
    pub traces: Vec<Trace>,
}

/// One category of a [`bar_chart`] with one value per series.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct BarGroup {
    /// Category label drawn under its bars, e.g. a task name.
    pub category: String,
    /// One value per series, in the order of the series names; a non-finite value draws
    /// no bar (a gap is left in its place).
    pub values: Vec<f64>,
}

// ---------------------------------------------------------------------------------------
// Public functions
// ---------------------------------------------------------------------------------------

/// Lines with markers, a legend, axis labels. PNG if path ends with .png, SVG if .svg.
///
/// The figure is 900×600 pixels. Markers are drawn on every point of a series of up to 40
/// points; longer series get markers on every n-th point (at most about 40), isolated
/// points (between gaps) always get one. The legend sits inside the plot, in the corner
/// that covers the fewest data. Returns [`PlotError::Empty`] when no series has a
/// drawable point.
pub fn line_chart(path: &Path, chart: &LineChart) -> Result<(), PlotError> {
    if prepare_lines(chart).is_none() {
        return Err(empty(path, format!("none of the {} series of \"{}\" has a drawable point", chart.series.len(), chart.title)));
    }
    let colors: Vec<RGBColor> = (0..chart.series.len()).map(palette).collect();
    render(path, &LineFigure { chart, colors })
}

/// A grid of line charts (small multiples), `cols` per row, one overall title.
///
/// Each panel is 400×300 pixels; `cols` is clamped to `1..=charts.len()`. When the charts
/// hold at most 10 distinct series names, a series keeps its colour across panels and
/// one legend is drawn under the title; otherwise each panel gets its own legend.
/// Charts without data are drawn as "no data" panels. Returns [`PlotError::Empty`] when
/// no chart has a drawable point.
pub fn line_chart_grid(path: &Path, title: &str, charts: &[LineChart], cols: usize) -> Result<(), PlotError> {
    if !charts.iter().any(|c| prepare_lines(c).is_some()) {
        return Err(empty(path, format!("none of the {} charts has a drawable point", charts.len())));
    }
    let names = distinct_names(charts.iter().flat_map(|c| c.series.iter().map(|s| &s.name)));
    let shared = names.len() <= PALETTE.len();
    let colors: Vec<Vec<RGBColor>> = charts.iter().map(|c| c.series.iter().enumerate().map(|(i, s)| if shared { palette(name_index(&names, &s.name)) } else { palette(i) }).collect()).collect();
    let legend = if shared { names.iter().enumerate().map(|(i, n)| LegendEntry { name: n.clone(), color: palette(i), swatch: Swatch::LineMarker }).collect() } else { Vec::new() };
    let grid = GridLayout::new(title, charts.len(), cols, &legend);
    render(path, &LineGridFigure { grid, charts, colors, legend, per_panel_legend: !shared })
}

/// 2-D scatter, one colour per group, legend (used for PCA of latent spaces: free vs cutting).
///
/// The figure is 900×600 pixels; points are small translucent discs so that dense
/// clouds stay readable. The legend sits inside the plot, in the corner that covers the
/// fewest points. Returns [`PlotError::Empty`] when no group has a finite point.
pub fn scatter(path: &Path, title: &str, x_label: &str, y_label: &str, groups: &[ScatterGroup]) -> Result<(), PlotError> {
    let mut xs = MinMax::default();
    let mut ys = MinMax::default();
    for g in groups {
        for &(x, y) in &g.points {
            if usable(x) && usable(y) {
                xs.add(x);
                ys.add(y);
            }
        }
    }
    let (Some(xr), Some(yr)) = (xs.get(), ys.get()) else {
        return Err(empty(path, format!("none of the {} scatter groups has a finite point", groups.len())));
    };
    render(path, &ScatterFigure { title, x_label, y_label, groups, x_range: padded_range(xr.0, xr.1, false), y_range: padded_range(yr.0, yr.1, false) })
}

/// Time-series panels: rows = channels (e.g. position, velocity, torque), cols = joints (6).
/// Each panel overlays several traces (e.g. "real", "synthetic"), x = time in s. Optional
/// shaded spans, e.g. where a cutting flag is 1 (`(start_s, end_s)` intervals drawn as
/// light grey background rectangles in every panel).
///
/// `panels` are laid out row by row, `cols` per row (clamped to `1..=panels.len()`); each
/// panel is 400×300 pixels. All panels share the time axis range; each has its own y
/// range. When there are at most 10 distinct trace names, a name keeps its colour in
/// every panel and one legend is drawn under the title; otherwise colours follow the
/// trace order within each panel and each panel gets its own legend. Spans that are not finite or lie outside the data's time range are ignored; the
/// bounds may come in either order. Panels without data are drawn as "no data" panels.
/// Returns [`PlotError::Empty`] when no trace has a drawable sample.
pub fn time_series_grid(path: &Path, title: &str, panels: &[Panel], cols: usize, shaded: &[(f64, f64)]) -> Result<(), PlotError> {
    let mut ts = MinMax::default();
    for p in panels {
        for tr in &p.traces {
            for (&t, &v) in tr.t_s.iter().zip(&tr.values) {
                if usable(t) && usable(v) {
                    ts.add(t);
                }
            }
        }
    }
    let Some(tr) = ts.get() else {
        return Err(empty(path, format!("none of the {} panels has a finite sample", panels.len())));
    };
    let names = distinct_names(panels.iter().flat_map(|p| p.traces.iter().map(|t| &t.name)));
    let shared = names.len() <= PALETTE.len();
    let legend = if shared { names.iter().enumerate().map(|(i, n)| LegendEntry { name: n.clone(), color: palette(i), swatch: Swatch::Line }).collect() } else { Vec::new() };
    let x_range = if degenerate(tr.0, tr.1, false) { padded_range(tr.0, tr.1, false) } else { tr };
    let spans: Vec<(f64, f64)> = shaded.iter().filter(|(a, b)| usable(*a) && usable(*b)).map(|&(a, b)| (a.min(b).max(x_range.0), a.max(b).min(x_range.1))).filter(|(a, b)| a < b).collect();
    let grid = GridLayout::new(title, panels.len(), cols, &legend);
    render(path, &TimeSeriesFigure { grid, panels, names, legend, per_panel_legend: !shared, x_range, spans })
}

/// Grouped bar chart: categories on x, one bar per series within each category (e.g. F1
/// per task, bars = models).
///
/// The figure is 900×600 pixels (wider when there are many bars). The number of series
/// is the larger of `series_names.len()` and the longest `values`; series without a name
/// are called "series N". Bars start at zero (the axis always includes zero), values are
/// printed on the bars when they fit, category labels turn vertical when they do not
/// fit side by side, and the legend is drawn above the plot so it never covers a bar.
/// Returns [`PlotError::Empty`] when there is no group or no finite value.
pub fn bar_chart(path: &Path, title: &str, y_label: &str, series_names: &[String], groups: &[BarGroup]) -> Result<(), PlotError> {
    let mut vs = MinMax::default();
    for g in groups {
        for &v in &g.values {
            if usable(v) {
                vs.add(v);
            }
        }
    }
    let Some((lo, hi)) = vs.get() else {
        return Err(empty(path, format!("none of the {} bar groups has a finite value", groups.len())));
    };
    let n_series = groups.iter().map(|g| g.values.len()).max().unwrap_or(0).max(series_names.len());
    let legend: Vec<LegendEntry> = (0..n_series)
        .map(|j| LegendEntry {
            name: match series_names.get(j) {
                Some(n) => n.clone(),
                None => format!("series {}", j + 1),
            },
            color: palette(j),
            swatch: Swatch::Bar,
        })
        .collect();
    let (lo, hi) = (lo.min(0.0), hi.max(0.0));
    let y_range = if degenerate(lo, hi, false) {
        (0.0, 1.0)
    } else {
        let span = hi - lo;
        (if lo < 0.0 { lo - 0.08 * span } else { 0.0 }, if hi > 0.0 { hi + 0.08 * span } else { 0.0 })
    };
    // Wider figure when the bars would get thinner than ~12 px.
    let width = (groups.len() * n_series.max(1) * 16 + 200).clamp(SINGLE_W as usize, 4000) as u32;
    render(path, &BarFigure { title, y_label, groups, n_series, legend, y_range, width })
}

// ---------------------------------------------------------------------------------------
// Output
// ---------------------------------------------------------------------------------------

const SINGLE_W: u32 = 900;
const SINGLE_H: u32 = 600;
const PANEL_W: u32 = 400;
const PANEL_H: u32 = 300;
/// Largest accepted figure side in pixels (protects against absurd grids).
const MAX_SIDE: u32 = 30_000;

static FONT_BYTES: &[u8] = include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/fonts/DejaVuSans.ttf"));
const FONT: &str = "sans-serif";

/// Registers the embedded font with plotters, once per process.
fn ensure_font() -> Result<(), String> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES).is_ok());
    if ok {
        Ok(())
    } else {
        Err("the embedded DejaVuSans font could not be loaded".to_string())
    }
}

fn empty(path: &Path, what: String) -> PlotError {
    PlotError::Empty { path: path.to_path_buf(), what }
}

/// Converts any displayable error into the message of a [`PlotError::Draw`].
trait OrMsg<T> {
    fn msg(self) -> Result<T, String>;
}

impl<T, E: std::fmt::Display> OrMsg<T> for Result<T, E> {
    fn msg(self) -> Result<T, String> {
        self.map_err(|e| e.to_string())
    }
}

/// A figure that can be drawn on any plotters backend.
trait Figure {
    /// Width and height in pixels.
    fn size(&self) -> (u32, u32);
    /// Draws the whole figure on `root` (which is blank).
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

#[derive(Clone, Copy)]
enum Format {
    Png,
    Svg,
}

/// Draws `fig` into a temporary file beside `path`, then renames it onto `path`.
fn render<F: Figure>(path: &Path, fig: &F) -> Result<(), PlotError> {
    let fail = |message: String| PlotError::Draw { path: path.to_path_buf(), message };
    let ext = path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).unwrap_or_default();
    let format = match ext.as_str() {
        "png" => Format::Png,
        "svg" => Format::Svg,
        _ => return Err(fail(format!("unsupported file extension {:?} (expected .png or .svg)", ext))),
    };
    let file_name = path.file_name().and_then(|n| n.to_str()).ok_or_else(|| fail("the path has no (UTF-8) file name".to_string()))?;
    let tmp = path.with_file_name(format!(".{file_name}.tmp.{ext}"));
    ensure_font().map_err(fail)?;
    let (w, h) = fig.size();
    if w == 0 || h == 0 || w > MAX_SIDE || h > MAX_SIDE {
        return Err(fail(format!("figure size {w}x{h} px is outside 1..={MAX_SIDE} px per side")));
    }
    let result = match format {
        Format::Png => {
            // The backend is dropped at the end of this block; after a failed draw its
            // drop handler may still write the partial image to `tmp`, removed below.
            let root = BitMapBackend::new(&tmp, (w, h)).into_drawing_area();
            fig.draw(&root).and_then(|()| root.present().map_err(|e| format!("cannot write the temporary file {}: {e}", tmp.display())))
        }
        Format::Svg => {
            let mut svg = String::new();
            let drawn = {
                let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
                fig.draw(&root).and_then(|()| root.present().msg())
            };
            drawn.and_then(|()| std::fs::write(&tmp, svg.as_bytes()).map_err(|e| format!("cannot write the temporary file {}: {e}", tmp.display())))
        }
    };
    if let Err(message) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(fail(message));
    }
    if let Err(e) = std::fs::rename(&tmp, path) {
        let _ = std::fs::remove_file(&tmp);
        return Err(fail(format!("cannot move {} into place: {e}", tmp.display())));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// Colours, fonts, sizes
// ---------------------------------------------------------------------------------------

/// matplotlib's "tab10" palette.
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

fn palette(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

const TEXT: RGBColor = RGBColor(20, 20, 20);
const FAINT: RGBColor = RGBColor(120, 120, 120);
const SHADE: RGBColor = RGBColor(110, 110, 110);

fn font(px: u32) -> FontDesc<'static> {
    (FONT, px as f64).into_font()
}

fn text_style(px: u32) -> TextStyle<'static> {
    font(px).color(&TEXT)
}

/// Text size in pixels (0×0 for empty text or a font error).
fn text_size(text: &str, px: u32) -> (i32, i32) {
    if text.is_empty() {
        return (0, 0);
    }
    font(px).box_size(text).map(|(w, h)| (w as i32, h as i32)).unwrap_or((0, 0))
}

/// Sizes of one chart: the single 900×600 charts and the 400×300 grid panels.
struct Look {
    title: u32,
    label: u32,
    tick: u32,
    legend: u32,
    x_labels: usize,
    y_labels: usize,
    line: u32,
    marker: i32,
    margin: i32,
}

const BIG: Look = Look { title: 24, label: 17, tick: 14, legend: 15, x_labels: 10, y_labels: 10, line: 2, marker: 3, margin: 14 };

const SMALL: Look = Look { title: 15, label: 13, tick: 12, legend: 12, x_labels: 6, y_labels: 6, line: 1, marker: 2, margin: 8 };

// ---------------------------------------------------------------------------------------
// Axes
// ---------------------------------------------------------------------------------------

/// A linear or base-10 logarithmic value axis with tidy tick labels.
#[derive(Clone)]
struct ValueAxis {
    lo: f64,
    hi: f64,
    log: bool,
    /// Smallest distance between two labelled ticks (decides the digits shown).
    step: f64,
}

impl ValueAxis {
    /// An axis over `lo..hi` that will be drawn with (at most about) `labels` labels.
    fn new((lo, hi): (f64, f64), log: bool, labels: usize) -> Self {
        // Callers pass sanitised ranges; this only guards against a hang or panic in the
        // tick code should one slip through.
        let ok = lo.is_finite() && hi.is_finite() && lo < hi && (!log || lo > 0.0);
        let (lo, hi) = match (ok, log) {
            (true, _) => (lo, hi),
            (false, false) => (0.0, 1.0),
            (false, true) => (1.0, 10.0),
        };
        let mut axis = Self { lo, hi, log, step: nice_step((hi - lo) / (labels.max(2) - 1) as f64) };
        // The mesh asks for exactly these labelled ticks; format them with the digits
        // their actual spacing needs.
        let ticks = axis.key_points(labels.max(2));
        let min_gap = ticks.windows(2).map(|w| (w[1] - w[0]).abs()).filter(|d| *d > 0.0).fold(f64::INFINITY, f64::min);
        if min_gap.is_finite() {
            axis.step = min_gap;
        }
        axis
    }

    fn t(&self, v: f64) -> f64 {
        if self.log {
            v.log10()
        } else {
            v
        }
    }

    /// Pixel position of `v` within `0..len` (increasing with `v`).
    fn px(&self, v: f64, len: i32) -> i32 {
        self.map(&v, (0, len))
    }
}

impl Ranged for ValueAxis {
    type FormatOption = NoDefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let (a, b) = (self.t(self.lo), self.t(self.hi));
        let f = (self.t(*value) - a) / (b - a);
        // Far-off values are pinned a little outside the area (plotters clamps to it).
        let f = if f.is_nan() { 0.0 } else { f.clamp(-4.0, 5.0) };
        (limit.0 as f64 + f * (limit.1 - limit.0) as f64).round() as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        let max = hint.max_num_points();
        if max == 0 {
            return Vec::new();
        }
        if self.log {
            let light = hint.weight().allow_light_points() && max > hint.bold_points();
            log_ticks(self.lo, self.hi, max, light)
        } else {
            RangedCoordf64::from(self.lo..self.hi).key_points(max)
        }
    }

    fn range(&self) -> Range<f64> {
        self.lo..self.hi
    }
}

impl ValueFormatter<f64> for ValueAxis {
    fn format_ext(&self, value: &f64) -> String {
        let v = *value;
        if self.log {
            // Ticks are 1-2-5 decades, or linear within a narrow range: show enough digits
            // for the linear case, trailing zeros trimmed.
            let sig = (self.hi.log10().floor() - decade(self.step) + 1.0).clamp(2.0, 6.0);
            return fmt_sig(v, sig as usize);
        }
        let step = self.step;
        let v = if v.abs() < step * 1e-6 { 0.0 } else { v };
        let m = self.lo.abs().max(self.hi.abs());
        if !(1e-3..1e5).contains(&m) {
            if v == 0.0 {
                return "0".to_string();
            }
            let sig = (v.abs().log10().floor() - decade(step) + 1.0).clamp(1.0, 6.0);
            sci(v, sig as usize - 1)
        } else {
            let decimals = (-decade(step)).clamp(0.0, 8.0) as usize;
            format!("{:.*}", decimals, v)
        }
    }
}

/// Tick positions of a log axis: decades with 1-2-5 (or 1..9) subdivisions, thinned
/// decades for very wide ranges, linear ticks for ranges narrower than ~2.5×.
fn log_ticks(lo: f64, hi: f64, max: usize, light: bool) -> Vec<f64> {
    let d0 = (lo.log10().floor() as i32).clamp(-330, 330);
    let d1 = (hi.log10().ceil() as i32).clamp(-330, 330);
    let gen = |mults: &[f64], step: i32| -> Vec<f64> {
        let mut out = Vec::new();
        let mut d = d0.div_euclid(step) * step;
        while d <= d1 {
            let base = 10f64.powi(d);
            for m in mults {
                let v = m * base;
                if v >= lo * (1.0 - 1e-9) && v <= hi * (1.0 + 1e-9) {
                    out.push(v);
                }
            }
            d += step;
        }
        out
    };
    const ALL: [f64; 9] = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0];
    if light {
        let v = gen(&ALL, 1);
        if v.len() <= max {
            return v;
        }
    }
    let v = gen(&[1.0, 2.0, 5.0], 1);
    if v.len() >= 2 && v.len() <= max {
        return v;
    }
    if v.len() < 2 {
        let v = gen(&ALL, 1);
        if v.len() >= 2 && v.len() <= max {
            return v;
        }
        return RangedCoordf64::from(lo..hi).key_points(max);
    }
    let v = gen(&[1.0], 1);
    if v.len() <= max {
        return v;
    }
    let step = v.len().div_ceil(max.max(1)) as i32;
    gen(&[1.0], step.max(1))
}

/// The power of ten of a tick step (`floor(log10(step))`, tolerant of rounding:
/// 0.09999999999 counts as 0.1).
fn decade(step: f64) -> f64 {
    (step.log10() + 1e-6).floor()
}

/// Smallest of 1, 2, 5 × 10^k that is at least `raw`.
fn nice_step(raw: f64) -> f64 {
    if raw.is_nan() || raw <= 0.0 || raw.is_infinite() {
        return 1.0;
    }
    let e = 10f64.powf(raw.log10().floor());
    for m in [1.0, 2.0, 5.0, 10.0] {
        if m * e >= raw * (1.0 - 1e-9) {
            return m * e;
        }
    }
    10.0 * e
}

/// Scientific notation with `decimals` mantissa decimals, trailing zeros trimmed ("1.5e-4").
fn sci(v: f64, decimals: usize) -> String {
    let s = format!("{:.*e}", decimals, v);
    match s.split_once('e') {
        Some((mant, exp)) => {
            let mant = if mant.contains('.') { mant.trim_end_matches('0').trim_end_matches('.') } else { mant };
            format!("{mant}e{exp}")
        }
        None => s,
    }
}

/// `v` with `sig` significant digits, trailing zeros trimmed; scientific outside 1e-3..1e5.
fn fmt_sig(v: f64, sig: usize) -> String {
    if v == 0.0 || !v.is_finite() {
        return if v.is_finite() { "0".into() } else { format!("{v}") };
    }
    let sig = sig.max(1);
    let e = v.abs().log10().floor() as i32;
    if !(-3..5).contains(&e) {
        return sci(v, sig - 1);
    }
    let decimals = (sig as i32 - 1 - e).max(0) as usize;
    let s = format!("{:.*}", decimals, v);
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// Category axis of the bar chart: category `i` spans `i..i+1`, its label sits at `i+0.5`.
#[derive(Clone)]
struct CategoryAxis {
    names: Vec<String>,
    /// Draw no tick labels (the bar chart draws rotated labels itself).
    hide_labels: bool,
}

impl Ranged for CategoryAxis {
    type FormatOption = NoDefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let n = self.names.len().max(1) as f64;
        let f = (*value / n).clamp(-4.0, 5.0);
        let f = if f.is_nan() { 0.0 } else { f };
        (limit.0 as f64 + f * (limit.1 - limit.0) as f64).round() as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        // Light hints ask for grid lines: none on the category axis.
        if self.hide_labels || hint.max_num_points() > hint.bold_points() {
            return Vec::new();
        }
        (0..self.names.len()).map(|i| i as f64 + 0.5).collect()
    }

    fn range(&self) -> Range<f64> {
        0.0..self.names.len().max(1) as f64
    }
}

impl ValueFormatter<f64> for CategoryAxis {
    fn format_ext(&self, value: &f64) -> String {
        let i = value.floor();
        if i >= 0.0 && (i as usize) < self.names.len() {
            self.names[i as usize].clone()
        } else {
            String::new()
        }
    }
}

// ---------------------------------------------------------------------------------------
// Data preparation
// ---------------------------------------------------------------------------------------

/// Finite values beyond this magnitude are treated like non-finite ones.
const LIMIT: f64 = 1e300;
/// Smallest value kept on a log axis.
const LOG_MIN: f64 = 1e-300;

fn usable(v: f64) -> bool {
    v.is_finite() && v.abs() <= LIMIT
}

fn usable_y(v: f64, log: bool) -> bool {
    usable(v) && (!log || v >= LOG_MIN)
}

#[derive(Default)]
struct MinMax(Option<(f64, f64)>);

impl MinMax {
    fn add(&mut self, v: f64) {
        self.0 = Some(match self.0 {
            None => (v, v),
            Some((a, b)) => (a.min(v), b.max(v)),
        });
    }
    fn get(&self) -> Option<(f64, f64)> {
        self.0
    }
}

/// Whether `lo..hi` is too narrow to be an axis (constant data).
fn degenerate(lo: f64, hi: f64, log: bool) -> bool {
    if log {
        let d = hi.log10() - lo.log10();
        d.is_nan() || d <= 1e-6
    } else {
        let m = lo.abs().max(hi.abs());
        let d = hi - lo;
        d.is_nan() || d <= (1e-6 * m).max(1e-200)
    }
}

/// The data range `lo..=hi` widened by 5 % on each side; constant data gets a range
/// around the value (±10 % of it, ±1 around zero, half a decade on a log axis).
fn padded_range(lo: f64, hi: f64, log: bool) -> (f64, f64) {
    if log {
        let (a, b) = (lo.log10(), hi.log10());
        if degenerate(lo, hi, true) {
            let c = 0.5 * (a + b);
            (10f64.powf(c - 0.5), 10f64.powf(c + 0.5))
        } else {
            // Kept within 1e-305..1e305 (so neither bound underflows to 0 or overflows).
            let p = 0.05 * (b - a);
            (10f64.powf((a - p).max(-305.0).min(a)), 10f64.powf((b + p).min(305.0).max(b)))
        }
    } else if degenerate(lo, hi, false) {
        let c = 0.5 * (lo + hi);
        let m = c.abs();
        let pad = if m > 1e-200 { 0.1 * m } else { 1.0 };
        (c - pad, c + pad)
    } else {
        let span = hi - lo;
        (lo - 0.05 * span, hi + 0.05 * span)
    }
}

/// The user's y range, sanitised; `None` when unusable.
fn user_range(r: Option<(f64, f64)>, log: bool) -> Option<(f64, f64)> {
    let (a, b) = r?;
    if !usable(a) || !usable(b) {
        return None;
    }
    let (lo, hi) = (a.min(b), a.max(b));
    if log && lo < LOG_MIN {
        return None;
    }
    Some(if degenerate(lo, hi, log) { padded_range(lo, hi, log) } else { (lo, hi) })
}

/// Splits points into runs of consecutive drawable points.
fn runs(points: impl Iterator<Item = (f64, f64)>, log: bool) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    let mut cur = Vec::new();
    for (x, y) in points {
        if usable(x) && usable_y(y, log) {
            cur.push((x, y));
        } else if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// Clips a run to `ylo..=yhi` (in log space on a log axis), splitting it where it leaves.
fn clip_run(run: &[(f64, f64)], (ylo, yhi): (f64, f64), log: bool) -> Vec<Vec<(f64, f64)>> {
    let t = |y: f64| if log { y.log10() } else { y };
    let inv = |t: f64| if log { 10f64.powf(t) } else { t };
    let (tlo, thi) = (t(ylo), t(yhi));
    let inside = |ty: f64| ty >= tlo && ty <= thi;
    let mut out = Vec::new();
    if run.len() == 1 {
        if inside(t(run[0].1)) {
            out.push(run.to_vec());
        }
        return out;
    }
    let mut cur: Vec<(f64, f64)> = Vec::new();
    for w in run.windows(2) {
        let ((x0, y0), (x1, y1)) = (w[0], w[1]);
        let (t0, t1) = (t(y0), t(y1));
        let dt = t1 - t0;
        let (mut s0, mut s1) = (0.0f64, 1.0f64);
        if dt == 0.0 {
            if !inside(t0) {
                if !cur.is_empty() {
                    out.push(std::mem::take(&mut cur));
                }
                continue;
            }
        } else {
            let sa = (tlo - t0) / dt;
            let sb = (thi - t0) / dt;
            s0 = s0.max(sa.min(sb));
            s1 = s1.min(sa.max(sb));
            if s0 > s1 {
                if !cur.is_empty() {
                    out.push(std::mem::take(&mut cur));
                }
                continue;
            }
        }
        let at = |s: f64| (x0 + s * (x1 - x0), inv(t0 + s * dt));
        let p0 = if s0 <= 0.0 { (x0, y0) } else { at(s0) };
        let p1 = if s1 >= 1.0 { (x1, y1) } else { at(s1) };
        if cur.is_empty() {
            cur.push(p0);
        }
        cur.push(p1);
        if s1 < 1.0 {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// A line chart ready to draw.
struct PreparedLines {
    /// Per series: runs of drawable points (clipped to the y range).
    runs: Vec<Vec<Vec<(f64, f64)>>>,
    /// Per series: marker positions.
    markers: Vec<Vec<(f64, f64)>>,
    /// Per series: error bars `(x, low, high)`, clipped to the y range.
    errors: Vec<Vec<(f64, f64, f64)>>,
    x_range: (f64, f64),
    y_range: (f64, f64),
}

/// Most markers drawn per series.
const MAX_MARKERS: usize = 40;

fn prepare_lines(chart: &LineChart) -> Option<PreparedLines> {
    let log = chart.log_y;
    let raw: Vec<Vec<Vec<(f64, f64)>>> = chart.series.iter().map(|s| runs(s.points.iter().copied(), log)).collect();
    let mut xs = MinMax::default();
    let mut ys = MinMax::default();
    for &(x, y) in raw.iter().flatten().flatten() {
        xs.add(x);
        ys.add(y);
    }
    // A chart needs a drawable point; its error bars widen the automatic ranges.
    xs.get()?;
    let bar_ok = |&(x, lo, hi): &(f64, f64, f64)| usable(x) && usable(lo) && usable(hi) && (!log || (lo > 0.0 && hi > 0.0));
    for &(x, lo, hi) in chart.series.iter().flat_map(|s| s.errors.iter()).filter(|b| bar_ok(b)) {
        xs.add(x);
        ys.add(lo);
        ys.add(hi);
    }
    let (xr, yr) = (xs.get()?, ys.get()?);
    let x_range = padded_range(xr.0, xr.1, false);
    let fixed = user_range(chart.y_range, log);
    let y_range = fixed.unwrap_or_else(|| padded_range(yr.0, yr.1, log));
    let mut all_runs = Vec::with_capacity(raw.len());
    let mut markers = Vec::with_capacity(raw.len());
    for series in &raw {
        let n: usize = series.iter().map(Vec::len).sum();
        let every = n.div_ceil(MAX_MARKERS).max(1);
        let mut m = Vec::new();
        let mut k = 0usize;
        for run in series {
            for &(x, y) in run {
                if (run.len() == 1 || k.is_multiple_of(every)) && y >= y_range.0 && y <= y_range.1 {
                    m.push((x, y));
                }
                k += 1;
            }
        }
        markers.push(m);
        all_runs.push(match fixed {
            Some(r) => series.iter().flat_map(|run| clip_run(run, r, log)).collect(),
            None => series.clone(),
        });
    }
    let (ylo, yhi) = (y_range.0.min(y_range.1), y_range.0.max(y_range.1));
    let errors =
        chart.series.iter().map(|s| s.errors.iter().filter(|b| bar_ok(b)).map(|&(x, lo, hi)| (x, lo.min(hi).max(ylo), hi.max(lo).min(yhi))).filter(|(_, lo, hi)| lo <= hi).collect()).collect();
    Some(PreparedLines { runs: all_runs, markers, errors, x_range, y_range })
}

/// Distinct non-empty names in order of first appearance.
fn distinct_names<'a>(names: impl Iterator<Item = &'a String>) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for n in names {
        if !n.is_empty() && !out.iter().any(|o| o == n) {
            out.push(n.clone());
        }
    }
    out
}

/// Index of `name` in `names` (unknown or empty names share the index after the last).
fn name_index(names: &[String], name: &str) -> usize {
    names.iter().position(|n| n == name).unwrap_or(names.len())
}

// ---------------------------------------------------------------------------------------
// Legends
// ---------------------------------------------------------------------------------------

#[derive(Clone, Copy)]
enum Swatch {
    /// A line with a marker.
    LineMarker,
    /// A plain line.
    Line,
    /// A disc.
    Dot,
    /// A filled box.
    Bar,
}

#[derive(Clone)]
struct LegendEntry {
    name: String,
    color: RGBColor,
    swatch: Swatch,
}

const SWATCH_W: i32 = 26;
const SWATCH_GAP: i32 = 6;
const LEGEND_PAD: i32 = 8;

fn row_height(font_px: u32) -> i32 {
    font_px as i32 + 7
}

/// Size of a framed, one-entry-per-row legend box.
fn legend_box_size(entries: &[LegendEntry], font_px: u32) -> (i32, i32) {
    let text_w = entries.iter().map(|e| text_size(&e.name, font_px).0).max().unwrap_or(0);
    (2 * LEGEND_PAD + SWATCH_W + SWATCH_GAP + text_w, 2 * LEGEND_PAD - 4 + entries.len() as i32 * row_height(font_px))
}

fn draw_swatch<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, e: &LegendEntry, x: i32, yc: i32) -> Result<(), String> {
    let c = e.color;
    match e.swatch {
        Swatch::LineMarker | Swatch::Line => {
            area.draw(&PathElement::new(vec![(x, yc), (x + SWATCH_W, yc)], c.stroke_width(2))).msg()?;
            if let Swatch::LineMarker = e.swatch {
                area.draw(&Circle::new((x + SWATCH_W / 2, yc), 3, c.filled())).msg()?;
            }
        }
        Swatch::Dot => {
            area.draw(&Circle::new((x + SWATCH_W / 2, yc), 4, c.filled())).msg()?;
        }
        Swatch::Bar => {
            area.draw(&Rectangle::new([(x + 3, yc - 6), (x + SWATCH_W - 3, yc + 6)], c.filled())).msg()?;
        }
    }
    Ok(())
}

/// Draws a framed legend box with its top-left corner at `(x, y)` of `area`.
fn draw_legend_box<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, entries: &[LegendEntry], font_px: u32, (x, y): (i32, i32)) -> Result<(), String> {
    let (w, h) = legend_box_size(entries, font_px);
    area.draw(&Rectangle::new([(x, y), (x + w, y + h)], WHITE.mix(0.85).filled())).msg()?;
    area.draw(&Rectangle::new([(x, y), (x + w, y + h)], RGBColor(170, 170, 170).stroke_width(1))).msg()?;
    let style = text_style(font_px).pos(Pos::new(HPos::Left, VPos::Center));
    for (i, e) in entries.iter().enumerate() {
        let yc = y + LEGEND_PAD - 2 + i as i32 * row_height(font_px) + row_height(font_px) / 2;
        draw_swatch(area, e, x + LEGEND_PAD, yc)?;
        area.draw_text(&e.name, &style, (x + LEGEND_PAD + SWATCH_W + SWATCH_GAP, yc)).msg()?;
    }
    Ok(())
}

/// Splits legend entries into centred rows fitting `width` (for a horizontal strip).
fn strip_rows(entries: &[LegendEntry], font_px: u32, width: i32) -> Vec<Vec<usize>> {
    let mut rows: Vec<Vec<usize>> = Vec::new();
    let mut used = 0;
    for (i, e) in entries.iter().enumerate() {
        let w = strip_entry_width(e, font_px);
        match rows.last_mut() {
            Some(row) if used + w <= width => {
                row.push(i);
                used += w;
            }
            _ => {
                rows.push(vec![i]);
                used = w;
            }
        }
    }
    rows
}

fn strip_entry_width(e: &LegendEntry, font_px: u32) -> i32 {
    SWATCH_W + SWATCH_GAP + text_size(&e.name, font_px).0 + 22
}

/// Draws a horizontal legend strip (rows centred) filling `area`.
fn draw_legend_strip<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, entries: &[LegendEntry], font_px: u32) -> Result<(), String> {
    let (w, _) = area.dim_in_pixel();
    let style = text_style(font_px).pos(Pos::new(HPos::Left, VPos::Center));
    for (r, row) in strip_rows(entries, font_px, w as i32 - 40).iter().enumerate() {
        let total: i32 = row.iter().map(|&i| strip_entry_width(&entries[i], font_px)).sum::<i32>() - 22;
        let mut x = (w as i32 - total) / 2;
        let yc = r as i32 * row_height(font_px) + row_height(font_px) / 2;
        for &i in row {
            let e = &entries[i];
            draw_swatch(area, e, x, yc)?;
            area.draw_text(&e.name, &style, (x + SWATCH_W + SWATCH_GAP, yc)).msg()?;
            x += strip_entry_width(e, font_px);
        }
    }
    Ok(())
}

/// Picks the top-left corner (in plot-area pixels) for a `w`×`h` legend: of the four
/// corners, then the middles of the right, left, top and bottom edges (in that order
/// of preference), the place whose box covers the fewest of the sampled data pixels `pts`.
fn legend_corner(pts: &[(i32, i32)], (w, h): (i32, i32), (pw, ph): (i32, i32)) -> (i32, i32) {
    let inset = 8;
    let (right, bottom) = (pw - w - inset, ph - h - inset);
    let (mid_x, mid_y) = ((pw - w) / 2, (ph - h) / 2);
    let corners = [(right, inset), (inset, inset), (right, bottom), (inset, bottom), (right, mid_y), (inset, mid_y), (mid_x, inset), (mid_x, bottom)];
    let mut best = corners[0];
    let mut best_n = usize::MAX;
    for c in corners {
        let n = pts.iter().filter(|&&(x, y)| x >= c.0 - 4 && x <= c.0 + w + 4 && y >= c.1 - 4 && y <= c.1 + h + 4).count();
        if n < best_n {
            best_n = n;
            best = c;
        }
    }
    best
}

/// Pixel samples (within a `pw`×`ph` plot area, y downwards) along the runs.
fn sample_pixels(runs: &[Vec<(f64, f64)>], xa: &ValueAxis, ya: &ValueAxis, (pw, ph): (i32, i32), out: &mut Vec<(i32, i32)>) {
    for run in runs {
        let px: Vec<(i32, i32)> = run.iter().map(|&(x, y)| (xa.px(x, pw), ph - ya.px(y, ph))).collect();
        if let Some(&first) = px.first() {
            out.push(first);
        }
        for w in px.windows(2) {
            let (a, b) = (w[0], w[1]);
            let d = ((b.0 - a.0).abs()).max((b.1 - a.1).abs());
            let n = (d / 6).clamp(1, 400);
            for k in 1..=n {
                out.push((a.0 + (b.0 - a.0) * k / n, a.1 + (b.1 - a.1) * k / n));
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// Chart building blocks
// ---------------------------------------------------------------------------------------

type ValueChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<ValueAxis, ValueAxis>>;

/// Width of the left label area: widest tick label plus the rotated axis label.
fn y_area_width(ya: &ValueAxis, look: &Look, has_desc: bool) -> u32 {
    let widest = ya.key_points(look.y_labels).iter().map(|v| text_size(&ya.format_ext(v), look.tick).0).max().unwrap_or(0);
    (widest + 14 + if has_desc { look.label as i32 + 10 } else { 0 }).max(30) as u32
}

fn x_area_height(look: &Look, has_desc: bool) -> u32 {
    look.tick + 12 + if has_desc { look.label + 6 } else { 0 }
}

/// Builds a chart with value axes on `area` and draws its caption and mesh.
fn value_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    look: &Look,
    title: &str,
    (xa, ya): (ValueAxis, ValueAxis),
    (x_desc, y_desc): (&str, &str),
) -> Result<ValueChart<'a, DB>, String> {
    let mut builder = ChartBuilder::on(area);
    builder.margin(look.margin).margin_right(look.margin + 10).x_label_area_size(x_area_height(look, !x_desc.is_empty())).y_label_area_size(y_area_width(&ya, look, !y_desc.is_empty()));
    if !title.is_empty() {
        builder.caption(title, text_style(look.title));
    }
    let mut chart = builder.build_cartesian_2d(xa, ya).msg()?;
    let mut mesh = chart.configure_mesh();
    mesh.x_labels(look.x_labels)
        .y_labels(look.y_labels)
        .label_style(text_style(look.tick))
        .axis_desc_style(text_style(look.label))
        .bold_line_style(BLACK.mix(0.12))
        .light_line_style(BLACK.mix(0.04))
        .max_light_lines(4)
        .axis_style(RGBColor(60, 60, 60));
    if !x_desc.is_empty() {
        mesh.x_desc(x_desc);
    }
    if !y_desc.is_empty() {
        mesh.y_desc(y_desc);
    }
    mesh.draw().msg()?;
    Ok(chart)
}

/// A panel without data: its title and a grey "no data".
fn draw_no_data<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, title: &str, look: &Look) -> Result<(), String> {
    let (w, h) = area.dim_in_pixel();
    let (w, h) = (w as i32, h as i32);
    if !title.is_empty() {
        area.draw_text(title, &text_style(look.title).pos(Pos::new(HPos::Center, VPos::Top)), (w / 2, look.margin)).msg()?;
    }
    area.draw(&Rectangle::new([(look.margin, look.margin + look.title as i32 + 10), (w - look.margin, h - look.margin)], RGBColor(200, 200, 200).stroke_width(1))).msg()?;
    area.draw_text("no data", &font(look.label).color(&FAINT).pos(Pos::new(HPos::Center, VPos::Center)), (w / 2, h / 2)).msg()
}

/// Draws one line chart on `area`; `colors[i]` is the colour of series `i`.
fn draw_line_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, chart: &LineChart, look: &Look, colors: &[RGBColor], legend: bool) -> Result<(), String> {
    let Some(prep) = prepare_lines(chart) else {
        return draw_no_data(area, &chart.title, look);
    };
    let xa = ValueAxis::new(prep.x_range, false, look.x_labels);
    let ya = ValueAxis::new(prep.y_range, chart.log_y, look.y_labels);
    let mut ctx = value_chart(area, look, &chart.title, (xa.clone(), ya.clone()), (&chart.x_label, &chart.y_label))?;
    for (i, (series_runs, markers)) in prep.runs.iter().zip(&prep.markers).enumerate() {
        let c = colors.get(i).copied().unwrap_or_else(|| palette(i));
        ctx.draw_series(series_runs.iter().filter(|r| r.len() >= 2).map(|r| PathElement::new(r.clone(), c.stroke_width(look.line)))).msg()?;
        ctx.draw_series(markers.iter().map(|&p| Circle::new(p, look.marker, c.filled()))).msg()?;
        ctx.draw_series(prep.errors[i].iter().map(|&(x, lo, hi)| PathElement::new(vec![(x, lo), (x, hi)], c.stroke_width(look.line.max(1))))).msg()?;
    }
    if legend {
        let entries: Vec<LegendEntry> = chart
            .series
            .iter()
            .enumerate()
            .filter(|(_, s)| !s.name.is_empty())
            .map(|(i, s)| LegendEntry { name: s.name.clone(), color: colors.get(i).copied().unwrap_or_else(|| palette(i)), swatch: Swatch::LineMarker })
            .collect();
        if !entries.is_empty() {
            let plot = ctx.plotting_area().strip_coord_spec();
            let (pw, ph) = plot.dim_in_pixel();
            let dim = (pw as i32, ph as i32);
            let mut pts = Vec::new();
            for r in &prep.runs {
                sample_pixels(r, &xa, &ya, dim, &mut pts);
            }
            let size = legend_box_size(&entries, look.legend);
            draw_legend_box(&plot, &entries, look.legend, legend_corner(&pts, size, dim))?;
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// Figures
// ---------------------------------------------------------------------------------------

struct LineFigure<'a> {
    chart: &'a LineChart,
    colors: Vec<RGBColor>,
}

impl Figure for LineFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (SINGLE_W, SINGLE_H)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        root.fill(&WHITE).msg()?;
        draw_line_panel(root, self.chart, &BIG, &self.colors, true)
    }
}

/// Layout of a grid figure: header (title and shared legend) above `rows`×`cols` panels.
struct GridLayout {
    title: String,
    n: usize,
    rows: usize,
    cols: usize,
    title_h: u32,
    legend_h: u32,
}

const GRID_TITLE_PX: u32 = 22;
const GRID_LEGEND_PX: u32 = 14;

impl GridLayout {
    fn new(title: &str, n: usize, cols: usize, legend: &[LegendEntry]) -> Self {
        let cols = cols.clamp(1, n.max(1));
        let rows = n.div_ceil(cols).max(1);
        let width = cols as u32 * PANEL_W;
        let title_h = if title.is_empty() { 8 } else { GRID_TITLE_PX + 22 };
        let legend_h = if legend.is_empty() {
            0
        } else {
            let rows = strip_rows(legend, GRID_LEGEND_PX, width as i32 - 40).len() as u32;
            rows * row_height(GRID_LEGEND_PX) as u32 + 6
        };
        Self { title: title.to_string(), n, rows, cols, title_h, legend_h }
    }

    fn size(&self) -> (u32, u32) {
        let w = (self.cols as u64 * PANEL_W as u64).min(u32::MAX as u64) as u32;
        let h = (self.rows as u64 * PANEL_H as u64 + (self.title_h + self.legend_h) as u64).min(u32::MAX as u64) as u32;
        (w, h)
    }

    /// Fills the root, draws the header and returns the panel areas (row by row).
    fn split<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, legend: &[LegendEntry]) -> Result<Vec<DrawingArea<DB, Shift>>, String> {
        root.fill(&WHITE).msg()?;
        let (header, body) = root.split_vertically(self.title_h + self.legend_h);
        if !self.title.is_empty() {
            let (w, _) = header.dim_in_pixel();
            header.draw_text(&self.title, &text_style(GRID_TITLE_PX).pos(Pos::new(HPos::Center, VPos::Center)), (w as i32 / 2, self.title_h as i32 / 2 + 2)).msg()?;
        }
        if !legend.is_empty() {
            let (_, strip) = header.split_vertically(self.title_h);
            draw_legend_strip(&strip, legend, GRID_LEGEND_PX)?;
        }
        let mut cells = body.split_evenly((self.rows, self.cols));
        cells.truncate(self.n);
        Ok(cells)
    }
}

struct LineGridFigure<'a> {
    grid: GridLayout,
    charts: &'a [LineChart],
    colors: Vec<Vec<RGBColor>>,
    legend: Vec<LegendEntry>,
    per_panel_legend: bool,
}

impl Figure for LineGridFigure<'_> {
    fn size(&self) -> (u32, u32) {
        self.grid.size()
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let cells = self.grid.split(root, &self.legend)?;
        for ((cell, chart), colors) in cells.iter().zip(self.charts).zip(&self.colors) {
            draw_line_panel(cell, chart, &SMALL, colors, self.per_panel_legend)?;
        }
        Ok(())
    }
}

struct ScatterFigure<'a> {
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
    groups: &'a [ScatterGroup],
    x_range: (f64, f64),
    y_range: (f64, f64),
}

impl Figure for ScatterFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (SINGLE_W, SINGLE_H)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        root.fill(&WHITE).msg()?;
        let look = &BIG;
        let xa = ValueAxis::new(self.x_range, false, look.x_labels);
        let ya = ValueAxis::new(self.y_range, false, look.y_labels);
        let mut ctx = value_chart(root, look, self.title, (xa.clone(), ya.clone()), (self.x_label, self.y_label))?;
        let (pw, ph) = ctx.plotting_area().dim_in_pixel();
        let dim = (pw as i32, ph as i32);
        let mut pts = Vec::new();
        for (i, g) in self.groups.iter().enumerate() {
            let c = palette(i);
            let finite: Vec<(f64, f64)> = g.points.iter().copied().filter(|&(x, y)| usable(x) && usable(y)).collect();
            ctx.draw_series(finite.iter().map(|&p| Circle::new(p, 3, c.mix(0.6).filled()))).msg()?;
            pts.extend(finite.iter().map(|&(x, y)| (xa.px(x, dim.0), dim.1 - ya.px(y, dim.1))));
        }
        let entries: Vec<LegendEntry> =
            self.groups.iter().enumerate().filter(|(_, g)| !g.name.is_empty()).map(|(i, g)| LegendEntry { name: g.name.clone(), color: palette(i), swatch: Swatch::Dot }).collect();
        if !entries.is_empty() {
            let plot = ctx.plotting_area().strip_coord_spec();
            let size = legend_box_size(&entries, look.legend);
            draw_legend_box(&plot, &entries, look.legend, legend_corner(&pts, size, dim))?;
        }
        Ok(())
    }
}

struct TimeSeriesFigure<'a> {
    grid: GridLayout,
    panels: &'a [Panel],
    names: Vec<String>,
    legend: Vec<LegendEntry>,
    per_panel_legend: bool,
    x_range: (f64, f64),
    spans: Vec<(f64, f64)>,
}

impl TimeSeriesFigure<'_> {
    fn draw_panel<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>, panel: &Panel) -> Result<(), String> {
        let look = &SMALL;
        let trace_runs: Vec<Vec<Vec<(f64, f64)>>> = panel.traces.iter().map(|t| runs(t.t_s.iter().copied().zip(t.values.iter().copied()), false)).collect();
        let mut ys = MinMax::default();
        for &(_, y) in trace_runs.iter().flatten().flatten() {
            ys.add(y);
        }
        let Some((lo, hi)) = ys.get() else {
            return draw_no_data(area, &panel.title, look);
        };
        let xa = ValueAxis::new(self.x_range, false, look.x_labels);
        let ya = ValueAxis::new(padded_range(lo, hi, false), false, look.y_labels);
        let (ylo, yhi) = (ya.lo, ya.hi);
        let mut ctx = value_chart(area, look, &panel.title, (xa.clone(), ya.clone()), ("time [s]", &panel.y_label))?;
        ctx.draw_series(self.spans.iter().map(|&(a, b)| Rectangle::new([(a, ylo), (b, yhi)], SHADE.mix(0.16).filled()))).msg()?;
        let color = |i: usize, t: &Trace| {
            if self.per_panel_legend {
                palette(i)
            } else {
                palette(name_index(&self.names, &t.name))
            }
        };
        for (i, (t, rs)) in panel.traces.iter().zip(&trace_runs).enumerate() {
            let c = color(i, t);
            ctx.draw_series(rs.iter().map(|r| if r.len() >= 2 { PathElement::new(r.clone(), c.stroke_width(look.line)).into_dyn() } else { Circle::new(r[0], 2, c.filled()).into_dyn() })).msg()?;
        }
        if self.per_panel_legend {
            let entries: Vec<LegendEntry> =
                panel.traces.iter().enumerate().filter(|(_, t)| !t.name.is_empty()).map(|(i, t)| LegendEntry { name: t.name.clone(), color: color(i, t), swatch: Swatch::Line }).collect();
            if !entries.is_empty() {
                let plot = ctx.plotting_area().strip_coord_spec();
                let (pw, ph) = plot.dim_in_pixel();
                let dim = (pw as i32, ph as i32);
                let mut pts = Vec::new();
                for r in &trace_runs {
                    sample_pixels(r, &xa, &ya, dim, &mut pts);
                }
                let size = legend_box_size(&entries, look.legend);
                draw_legend_box(&plot, &entries, look.legend, legend_corner(&pts, size, dim))?;
            }
        }
        Ok(())
    }
}

impl Figure for TimeSeriesFigure<'_> {
    fn size(&self) -> (u32, u32) {
        self.grid.size()
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let cells = self.grid.split(root, &self.legend)?;
        for (cell, panel) in cells.iter().zip(self.panels) {
            self.draw_panel(cell, panel)?;
        }
        Ok(())
    }
}

struct BarFigure<'a> {
    title: &'a str,
    y_label: &'a str,
    groups: &'a [BarGroup],
    n_series: usize,
    legend: Vec<LegendEntry>,
    y_range: (f64, f64),
    width: u32,
}

/// Fraction of a category's width taken by its bars.
const GROUP_FILL: f64 = 0.8;

impl Figure for BarFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (self.width, SINGLE_H)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        root.fill(&WHITE).msg()?;
        let look = &BIG;
        let (w, h) = root.dim_in_pixel();
        // Header: title, then the legend strip.
        let title_h = if self.title.is_empty() { 6 } else { look.title + 20 };
        let legend_rows = strip_rows(&self.legend, look.legend, w as i32 - 40).len() as u32;
        let legend_h = legend_rows * row_height(look.legend) as u32 + 4;
        let (header, body) = root.split_vertically(title_h + legend_h);
        if !self.title.is_empty() {
            header.draw_text(self.title, &text_style(look.title).pos(Pos::new(HPos::Center, VPos::Center)), (w as i32 / 2, title_h as i32 / 2 + 4)).msg()?;
        }
        let (_, strip) = header.split_vertically(title_h);
        draw_legend_strip(&strip, &self.legend, look.legend)?;

        let ya = ValueAxis::new(self.y_range, false, look.y_labels);
        let y_area = y_area_width(&ya, look, !self.y_label.is_empty());
        // Category labels: horizontal when they fit their slot, else vertical.
        let n = self.groups.len();
        let plot_w = w as i32 - y_area as i32 - 2 * look.margin - 10;
        let slot = plot_w / n.max(1) as i32;
        let widest = self.groups.iter().map(|g| text_size(&g.category, look.tick).0).max().unwrap_or(0);
        let vertical = widest > slot - 8;
        // Vertical labels use a smaller font and take at most 40 % of the height.
        let vtick = look.tick - 2;
        let max_label_h = (h as i32 * 2 / 5).max(40);
        let vwidest = self.groups.iter().map(|g| text_size(&g.category, vtick).0).max().unwrap_or(0);
        let x_area = if vertical { (vwidest + 16).min(max_label_h) as u32 } else { look.tick + 16 };
        let xa = CategoryAxis { names: self.groups.iter().map(|g| g.category.clone()).collect(), hide_labels: vertical };
        let mut ctx = ChartBuilder::on(&body).margin(look.margin).margin_top(4).margin_right(look.margin + 10).x_label_area_size(x_area).y_label_area_size(y_area).build_cartesian_2d(xa, ya).msg()?;
        let mut mesh = ctx.configure_mesh();
        mesh.disable_x_mesh()
            .x_labels(n.max(1))
            .y_labels(look.y_labels)
            .label_style(text_style(look.tick))
            .axis_desc_style(text_style(look.label))
            .bold_line_style(BLACK.mix(0.12))
            .light_line_style(BLACK.mix(0.04))
            .max_light_lines(4)
            .axis_style(RGBColor(60, 60, 60));
        if !self.y_label.is_empty() {
            mesh.y_desc(self.y_label);
        }
        mesh.draw().msg()?;

        let k = self.n_series.max(1);
        let bar_w = GROUP_FILL / k as f64;
        let (pw, _) = ctx.plotting_area().dim_in_pixel();
        let bar_px = pw as f64 / n.max(1) as f64 * bar_w;
        let value_px = 12;
        for j in 0..self.n_series {
            let c = palette(j);
            let bars: Vec<(f64, f64, f64)> = self
                .groups
                .iter()
                .enumerate()
                .filter_map(|(i, g)| {
                    let v = *g.values.get(j)?;
                    if !usable(v) {
                        return None;
                    }
                    let x0 = i as f64 + (1.0 - GROUP_FILL) / 2.0 + j as f64 * bar_w;
                    Some((x0 + 0.06 * bar_w, x0 + 0.94 * bar_w, v))
                })
                .collect();
            ctx.draw_series(bars.iter().map(|&(x0, x1, v)| Rectangle::new([(x0, 0.0), (x1, v)], c.filled()))).msg()?;
            // Values on the bars, where they fit.
            let labels: Vec<(f64, f64, String)> =
                bars.iter().map(|&(x0, x1, v)| (0.5 * (x0 + x1), v, fmt_sig(v, 3))).filter(|(_, _, s)| (text_size(s, value_px).0 as f64) < bar_px * 0.94 + 2.0).collect();
            ctx.draw_series(labels.iter().map(|(xc, v, s)| {
                let (dy, vpos) = if *v >= 0.0 { (-3, VPos::Bottom) } else { (3, VPos::Top) };
                EmptyElement::at((*xc, *v)) + Text::new(s.clone(), (0, dy), font(value_px).color(&RGBColor(50, 50, 50)).pos(Pos::new(HPos::Center, vpos)))
            }))
            .msg()?;
        }
        if self.y_range.0 < 0.0 {
            ctx.draw_series(std::iter::once(PathElement::new(vec![(0.0, 0.0), (n.max(1) as f64, 0.0)], RGBColor(60, 60, 60).stroke_width(1)))).msg()?;
        }
        if vertical {
            // Vertical category labels, drawn under the axis, reading bottom to top,
            // right-aligned to the axis.
            let style = text_style(vtick).transform(FontTransform::Rotate270).pos(Pos::new(HPos::Right, VPos::Center));
            for (i, g) in self.groups.iter().enumerate() {
                let (px, py) = ctx.backend_coord(&(i as f64 + 0.5, self.y_range.0));
                let label = ellipsize(&g.category, vtick, max_label_h - 16);
                root.draw_text(&label, &style, (px, py + 8)).msg()?;
            }
        }
        Ok(())
    }
}

/// Shortens `text` by replacing its middle with "…" until it is at most `max_w` pixels
/// wide (the middle goes, so that both a common prefix and a distinguishing end stay).
fn ellipsize(text: &str, px: u32, max_w: i32) -> String {
    if text_size(text, px).0 <= max_w {
        return text.to_string();
    }
    let chars: Vec<char> = text.chars().collect();
    for keep in (0..chars.len()).rev() {
        let head = keep.div_ceil(2);
        let tail = keep - head;
        let s: String = chars[..head].iter().chain(std::iter::once(&'…')).chain(&chars[chars.len() - tail..]).collect();
        if text_size(&s, px).0 <= max_w {
            return s;
        }
    }
    "…".to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn padded_ranges_are_never_empty() {
        for &(lo, hi) in &[(0.0, 0.0), (5.0, 5.0), (-1e-300, -1e-300), (1e300, 1e300), (1.0, 1.0 + 1e-12)] {
            let (a, b) = padded_range(lo, hi, false);
            assert!(a < b && a.is_finite() && b.is_finite(), "{lo} {hi} -> {a} {b}");
        }
        let (a, b) = padded_range(3.0, 3.0, true);
        assert!(a > 0.0 && a < 3.0 && b > 3.0);
        for &(lo, hi) in &[(1e-300, 1e300), (1e-300, 1e-300), (1e300, 1e300), (1e-300, 1.0)] {
            let (a, b) = padded_range(lo, hi, true);
            assert!(a > 0.0 && a <= lo && b >= hi && b.is_finite(), "{lo} {hi} -> {a} {b}");
        }
    }

    #[test]
    fn log_ticks_always_give_labels() {
        for &(lo, hi) in &[(2.0, 8.0), (1e-5, 1e5), (1e-300, 1e300), (0.9, 1.1), (1000.0, 1010.0), (0.5, 50.0)] {
            let t = log_ticks(lo, hi, 10, false);
            assert!(t.len() >= 2 && t.len() <= 12, "{lo} {hi}: {t:?}");
            assert!(t.iter().all(|v| *v >= lo * 0.999 && *v <= hi * 1.001), "{lo} {hi}: {t:?}");
        }
    }

    #[test]
    fn tick_labels_are_tidy() {
        let a = ValueAxis::new((0.0, 1.0), false, 10);
        assert_eq!(a.format_ext(&0.30000000000000004), "0.3");
        let a = ValueAxis::new((0.0, 3e6), false, 10);
        assert_eq!(a.format_ext(&1.5e6), "1.5e6");
        let a = ValueAxis::new((1e-4, 10.0), true, 10);
        assert_eq!(a.format_ext(&0.002), "0.002");
        assert_eq!(a.format_ext(&1e-4), "1e-4");
        assert_eq!(fmt_sig(0.8766, 3), "0.877");
    }

    #[test]
    fn tick_labels_are_distinct() {
        let ranges = [(0.58, 1.02), (0.0, 1.0), (-3.3, 7.1), (0.699, 0.951), (1e-9, 3e-9), (1e12, 1.02e12), (-0.001, 0.001), (999.9, 1000.1)];
        for &r in &ranges {
            for labels in [4, 6, 10] {
                for log in [false, true] {
                    if log && r.0 <= 0.0 {
                        continue;
                    }
                    let a = ValueAxis::new(r, log, labels);
                    let ticks = a.key_points(labels);
                    let texts: Vec<String> = ticks.iter().map(|v| a.format_ext(v)).collect();
                    let mut unique = texts.clone();
                    unique.dedup();
                    assert_eq!(unique.len(), texts.len(), "{r:?} log={log} {labels}: {texts:?}");
                    assert!(ticks.len() >= 2, "{r:?} log={log} {labels}: {texts:?}");
                }
            }
        }
    }

    #[test]
    fn clipping_splits_runs() {
        let run = [(0.0, 0.0), (1.0, 10.0), (2.0, 0.0)];
        let out = clip_run(&run, (-1.0, 5.0), false);
        assert_eq!(out.len(), 2);
        assert_eq!(out[0], vec![(0.0, 0.0), (0.5, 5.0)]);
        assert_eq!(out[1], vec![(1.5, 5.0), (2.0, 0.0)]);
    }
}
