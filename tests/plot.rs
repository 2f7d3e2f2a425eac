//! Tests of `cutbench::plot`: every figure kind is written as PNG (and some as SVG),
//! is deterministic, survives NaN/inf, reports empty input and unwritable paths.

use std::path::{Path, PathBuf};

use cutbench::plot::*;

const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];

/// Keeps the figures when `CUTBENCH_PLOT_TEST_DIR` is set (to look at them), else a temp dir.
struct OutDir {
    _tmp: Option<tempfile::TempDir>,
    dir: PathBuf,
}

fn out_dir(test: &str) -> OutDir {
    match std::env::var_os("CUTBENCH_PLOT_TEST_DIR") {
        Some(d) => {
            let dir = PathBuf::from(d).join(test);
            std::fs::create_dir_all(&dir).unwrap();
            OutDir { _tmp: None, dir }
        }
        None => {
            let tmp = tempfile::tempdir().unwrap();
            let dir = tmp.path().to_path_buf();
            OutDir { _tmp: Some(tmp), dir }
        }
    }
}

fn assert_png(path: &Path) -> Vec<u8> {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(bytes.starts_with(&PNG_SIGNATURE), "{} is not a PNG", path.display());
    assert!(bytes.len() > 5_000, "{} is only {} bytes", path.display(), bytes.len());
    bytes
}

fn assert_svg(path: &Path) -> Vec<u8> {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(bytes.starts_with(b"<svg"), "{} is not an SVG", path.display());
    assert!(bytes.len() > 5_000, "{} is only {} bytes", path.display(), bytes.len());
    bytes
}

/// Only the target remains in the directory: no temporary file is left behind.
fn assert_only(dir: &Path, names: &[&str]) {
    let mut found: Vec<String> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    found.sort();
    let mut want: Vec<String> = names.iter().map(|s| s.to_string()).collect();
    want.sort();
    assert_eq!(found, want);
}

/// Draws with `draw` twice (to two names) and checks the files are identical.
fn check_deterministic(dir: &Path, ext: &str, draw: impl Fn(&Path) -> Result<(), PlotError>) -> Vec<u8> {
    let a = dir.join(format!("a.{ext}"));
    let b = dir.join(format!("b.{ext}"));
    draw(&a).unwrap();
    draw(&b).unwrap();
    let (ba, bb) = if ext == "png" { (assert_png(&a), assert_png(&b)) } else { (assert_svg(&a), assert_svg(&b)) };
    assert!(ba == bb, "drawing the same figure twice gave different bytes");
    // Redrawing onto an existing file replaces it with the same bytes.
    draw(&a).unwrap();
    assert!(std::fs::read(&a).unwrap() == ba);
    ba
}

fn curve(n: usize, f: impl Fn(f64) -> f64) -> Vec<(f64, f64)> {
    (0..n).map(|i| (i as f64, f(i as f64))).collect()
}

fn loss_chart() -> LineChart {
    LineChart {
        title: "Training loss".into(),
        x_label: "epoch".into(),
        y_label: "loss".into(),
        series: vec![
            Series { name: "train".into(), points: curve(30, |x| 1.0 / (1.0 + 0.3 * x) + 0.02), errors: vec![] },
            Series { name: "validation".into(), points: curve(30, |x| 1.1 / (1.0 + 0.25 * x) + 0.05 + 0.01 * (x * 1.7).sin()), errors: vec![] },
            Series { name: "baseline".into(), points: vec![(0.0, 0.6), (29.0, 0.6)], errors: vec![] },
        ],
        log_y: false,
        y_range: None,
    }
}

fn assert_empty(r: Result<(), PlotError>) {
    match r {
        Err(PlotError::Empty { .. }) => {}
        other => panic!("expected PlotError::Empty, got {other:?}"),
    }
}

fn assert_draw_error(r: Result<(), PlotError>, path: &Path) {
    match r {
        Err(e @ PlotError::Draw { .. }) => {
            let PlotError::Draw { path: p, .. } = &e else { unreachable!() };
            assert_eq!(p, path);
            assert!(e.to_string().contains(&path.display().to_string()), "{e}");
        }
        other => panic!("expected PlotError::Draw, got {other:?}"),
    }
}

fn missing_dir_target(dir: &Path, name: &str) -> PathBuf {
    dir.join("does-not-exist").join(name)
}

// --- line_chart --------------------------------------------------------------------------

#[test]
fn line_chart_png_and_svg() {
    let out = out_dir("line_chart");
    let chart = loss_chart();
    check_deterministic(&out.dir, "png", |p| line_chart(p, &chart));
    check_deterministic(&out.dir, "svg", |p| line_chart(p, &chart));
    if out._tmp.is_some() {
        assert_only(&out.dir, &["a.png", "b.png", "a.svg", "b.svg"]);
    }
}

#[test]
fn line_chart_log_y_with_nan_and_non_positive_values() {
    let out = out_dir("line_chart_log");
    let mut chart = loss_chart();
    chart.log_y = true;
    chart.title = "Loss (log)".into();
    chart.series[0].points[3].1 = f64::NAN;
    chart.series[0].points[7].1 = -1.0;
    chart.series[0].points[8].1 = 0.0;
    chart.series[1].points[10] = (f64::INFINITY, 0.3);
    chart.series[1].points[11].1 = f64::NEG_INFINITY;
    chart.series[1].points.push((30.0, 1e-4));
    check_deterministic(&out.dir, "png", |p| line_chart(p, &chart));
}

#[test]
fn line_chart_constant_and_single_point_series() {
    let out = out_dir("line_chart_constant");
    let chart = LineChart {
        title: "Constant".into(),
        x_label: "x".into(),
        y_label: "y".into(),
        series: vec![Series { name: "flat".into(), points: curve(10, |_| 2.5), errors: vec![] }, Series { name: "one point".into(), points: vec![(4.0, 2.5)], errors: vec![] }],
        log_y: false,
        y_range: None,
    };
    check_deterministic(&out.dir, "png", |p| line_chart(p, &chart));
    // A single point at zero, x and y constant.
    let single = LineChart { series: vec![Series { name: "zero".into(), points: vec![(0.0, 0.0)], errors: vec![] }], ..chart.clone() };
    line_chart(&out.dir.join("single.png"), &single).unwrap();
    assert_png(&out.dir.join("single.png"));
    // Constant on a log axis.
    let log = LineChart { log_y: true, ..chart };
    line_chart(&out.dir.join("log.png"), &log).unwrap();
    assert_png(&out.dir.join("log.png"));
}

#[test]
fn line_chart_fixed_y_range_and_odd_ranges() {
    let out = out_dir("line_chart_range");
    let mut chart = loss_chart();
    chart.title = "F1, fixed range".into();
    chart.y_range = Some((0.5, 0.2)); // reversed on purpose: sorted
    check_deterministic(&out.dir, "png", |p| line_chart(p, &chart));
    // Degenerate or unusable ranges fall back to something drawable.
    for (i, r) in [(0.3, 0.3), (f64::NAN, 1.0), (0.0, f64::INFINITY)].into_iter().enumerate() {
        chart.y_range = Some(r);
        let p = out.dir.join(format!("range{i}.png"));
        line_chart(&p, &chart).unwrap();
        assert_png(&p);
    }
    // A non-positive range on a log axis is ignored.
    chart.log_y = true;
    chart.y_range = Some((0.0, 1.0));
    line_chart(&out.dir.join("log_range.png"), &chart).unwrap();
    // Huge and tiny magnitudes.
    let extreme = LineChart {
        series: vec![Series { name: "huge".into(), points: curve(20, |x| 1e12 + x * 1e9), errors: vec![] }, Series { name: "tiny".into(), points: curve(20, |x| 1e-9 * x), errors: vec![] }],
        y_range: None,
        ..loss_chart()
    };
    line_chart(&out.dir.join("extreme.png"), &extreme).unwrap();
    assert_png(&out.dir.join("extreme.png"));
    let nearly_constant = LineChart { series: vec![Series { name: "nearly constant".into(), points: curve(20, |x| 1000.0 + x * 1e-12), errors: vec![] }], ..extreme };
    line_chart(&out.dir.join("nearly_constant.png"), &nearly_constant).unwrap();
    // The ends of the f64 range, linear and log: drawn, no panic, no hang.
    let ends = LineChart {
        series: vec![Series { name: "ends".into(), points: vec![(-1e300, -1e300), (0.0, 1e-300), (1e300, 1e300), (2.0, f64::MAX), (3.0, f64::MIN_POSITIVE), (4.0, 5e-324)], errors: vec![] }],
        ..nearly_constant
    };
    line_chart(&out.dir.join("ends.png"), &ends).unwrap();
    let log_ends = LineChart { log_y: true, ..ends };
    line_chart(&out.dir.join("log_ends.png"), &log_ends).unwrap();
    assert_png(&out.dir.join("log_ends.png"));
}

#[test]
fn line_chart_empty_inputs() {
    let out = out_dir("line_chart_empty");
    let p = out.dir.join("empty.png");
    let mut chart = loss_chart();
    chart.series.clear();
    assert_empty(line_chart(&p, &chart));
    chart.series =
        vec![Series { name: "nothing".into(), points: vec![], errors: vec![] }, Series { name: "nan".into(), points: vec![(f64::NAN, 1.0), (1.0, f64::NAN), (f64::INFINITY, 0.0)], errors: vec![] }];
    assert_empty(line_chart(&p, &chart));
    // On a log axis, non-positive values alone are nothing to plot.
    chart.series = vec![Series { name: "non-positive".into(), points: vec![(0.0, 0.0), (1.0, -2.0)], errors: vec![] }];
    chart.log_y = true;
    assert_empty(line_chart(&p, &chart));
    assert!(!p.exists());
}

#[test]
fn line_chart_unwritable_path_and_bad_extension() {
    let out = out_dir("line_chart_errors");
    let chart = loss_chart();
    for name in ["x.png", "x.svg"] {
        let p = missing_dir_target(&out.dir, name);
        assert_draw_error(line_chart(&p, &chart), &p);
    }
    let p = out.dir.join("x.jpg");
    assert_draw_error(line_chart(&p, &chart), &p);
    assert!(!p.exists());
    // The target is a directory: rename fails, the temporary file is cleaned up.
    let d = out.dir.join("dir.png");
    std::fs::create_dir_all(&d).unwrap();
    assert_draw_error(line_chart(&d, &chart), &d);
    if out._tmp.is_some() {
        assert_only(&out.dir, &["dir.png"]);
    }
}

// --- line_chart_grid ---------------------------------------------------------------------

fn grid_charts() -> Vec<LineChart> {
    (0..5)
        .map(|k| LineChart {
            title: format!("task {k}"),
            x_label: "noise level".into(),
            y_label: "F1".into(),
            series: ["LSTM", "TCN", "Transformer"]
                .iter()
                .enumerate()
                .map(|(j, name)| Series { name: name.to_string(), points: curve(8, |x| 0.95 - 0.04 * x * (1.0 + 0.3 * j as f64) / (1.0 + k as f64 * 0.2)), errors: vec![] })
                .collect(),
            log_y: k == 4,
            y_range: if k == 0 { Some((0.0, 1.0)) } else { None },
        })
        .collect()
}

#[test]
fn line_chart_grid_png_and_svg() {
    let out = out_dir("line_chart_grid");
    let mut charts = grid_charts();
    charts[2].series[1].points[3].1 = f64::NAN;
    check_deterministic(&out.dir, "png", |p| line_chart_grid(p, "F1 against noise", &charts, 3));
    check_deterministic(&out.dir, "svg", |p| line_chart_grid(p, "F1 against noise", &charts, 3));
}

#[test]
fn line_chart_grid_odd_inputs() {
    let out = out_dir("line_chart_grid_odd");
    let mut charts = grid_charts();
    // One empty chart among drawable ones: drawn as "no data".
    charts[1].series.clear();
    for cols in [0, 1, 2, 100] {
        let p = out.dir.join(format!("cols{cols}.png"));
        line_chart_grid(&p, "", &charts, cols).unwrap();
        assert_png(&p);
    }
    // Many distinct series names: per-panel legends.
    let many: Vec<LineChart> = (0..4)
        .map(|k| LineChart {
            title: format!("chart {k}"),
            series: (0..4).map(|j| Series { name: format!("s{k}-{j}"), points: curve(5, |x| x * j as f64 + k as f64), errors: vec![] }).collect(),
            ..LineChart::default()
        })
        .collect();
    let p = out.dir.join("many_names.png");
    line_chart_grid(&p, "Many names", &many, 2).unwrap();
    assert_png(&p);

    let p = out.dir.join("empty.png");
    assert_empty(line_chart_grid(&p, "t", &[], 3));
    let all_empty = vec![LineChart::default(), LineChart::default()];
    assert_empty(line_chart_grid(&p, "t", &all_empty, 3));
    let p = missing_dir_target(&out.dir, "grid.png");
    assert_draw_error(line_chart_grid(&p, "t", &grid_charts(), 3), &p);
}

// --- scatter -----------------------------------------------------------------------------

/// Deterministic pseudo-random numbers in [0, 1).
fn lcg(seed: &mut u64) -> f64 {
    *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    (*seed >> 11) as f64 / (1u64 << 53) as f64
}

fn pca_groups() -> Vec<ScatterGroup> {
    let mut seed = 7;
    let mut blob = |cx: f64, cy: f64, s: f64, n: usize| -> Vec<(f64, f64)> {
        (0..n)
            .map(|_| {
                let (a, b) = (lcg(&mut seed), lcg(&mut seed));
                let r = (-2.0 * (a + 1e-12).ln()).sqrt() * s;
                let th = 2.0 * std::f64::consts::PI * b;
                (cx + r * th.cos(), cy + 0.6 * r * th.sin())
            })
            .collect()
    };
    vec![ScatterGroup { name: "free".into(), points: blob(-1.5, 0.3, 0.6, 300) }, ScatterGroup { name: "cutting".into(), points: blob(1.2, -0.4, 0.8, 300) }]
}

#[test]
fn scatter_png_and_svg() {
    let out = out_dir("scatter");
    let mut groups = pca_groups();
    groups[0].points.push((f64::NAN, 0.0));
    groups[1].points.push((0.0, f64::INFINITY));
    check_deterministic(&out.dir, "png", |p| scatter(p, "Latent space (PCA)", "PC 1", "PC 2", &groups));
    check_deterministic(&out.dir, "svg", |p| scatter(p, "Latent space (PCA)", "PC 1", "PC 2", &groups));
}

#[test]
fn scatter_edge_cases() {
    let out = out_dir("scatter_edge");
    // A single point (zero-width ranges in both directions).
    let one = vec![ScatterGroup { name: "one".into(), points: vec![(3.0, 3.0)] }];
    let p = out.dir.join("one.png");
    scatter(&p, "one", "x", "y", &one).unwrap();
    assert_png(&p);

    let p = out.dir.join("empty.png");
    assert_empty(scatter(&p, "t", "x", "y", &[]));
    let nan = vec![ScatterGroup { name: "nan".into(), points: vec![(f64::NAN, f64::NAN)] }];
    assert_empty(scatter(&p, "t", "x", "y", &nan));
    let p = missing_dir_target(&out.dir, "s.png");
    assert_draw_error(scatter(&p, "t", "x", "y", &pca_groups()), &p);
}

// --- time_series_grid --------------------------------------------------------------------

fn joint_panels() -> Vec<Panel> {
    let channels = [("position", "q [rad]"), ("velocity", "dq [rad/s]"), ("torque", "tau [N m]")];
    let mut panels = Vec::new();
    for (c, (channel, unit)) in channels.iter().enumerate() {
        for j in 0..6 {
            let t: Vec<f64> = (0..400).map(|i| i as f64 * 0.01).collect();
            let f = |t: f64, phase: f64| (t * (1.0 + j as f64 * 0.3) + phase).sin() * (1.0 + c as f64) + 0.2 * j as f64;
            let cutting = |t: f64| {
                if (1.0..2.5).contains(&t) {
                    0.8 * (t * 40.0).sin()
                } else {
                    0.0
                }
            };
            panels.push(Panel {
                title: format!("{channel}, joint {}", j + 1),
                y_label: unit.to_string(),
                traces: vec![
                    Trace { name: "real".into(), t_s: t.clone(), values: t.iter().map(|&t| f(t, 0.0) + if c == 2 { cutting(t) } else { 0.0 }).collect() },
                    Trace { name: "synthetic".into(), t_s: t.clone(), values: t.iter().map(|&t| f(t, 0.15)).collect() },
                ],
            });
        }
    }
    panels
}

#[test]
fn time_series_grid_png_and_svg() {
    let out = out_dir("time_series_grid");
    let mut panels = joint_panels();
    panels[4].traces[0].values[50] = f64::NAN;
    panels[5].traces[1].values[100] = f64::INFINITY;
    panels[7].traces[1].values.truncate(200); // length mismatch
    let spans = [(1.0, 2.5), (3.5, 3.2), (f64::NAN, 1.0), (10.0, 12.0)];
    check_deterministic(&out.dir, "png", |p| time_series_grid(p, "Episode 3: real vs synthetic", &panels, 6, &spans));
    check_deterministic(&out.dir, "svg", |p| time_series_grid(p, "Episode 3: real vs synthetic", &panels, 6, &spans));
}

#[test]
fn time_series_grid_edge_cases() {
    let out = out_dir("time_series_grid_edge");
    // Constant traces, one single sample, one empty panel.
    let panels = vec![
        Panel { title: "constant".into(), y_label: "v".into(), traces: vec![Trace { name: "flat".into(), t_s: vec![0.0, 1.0, 2.0], values: vec![1.0, 1.0, 1.0] }] },
        Panel { title: "one sample".into(), y_label: "v".into(), traces: vec![Trace { name: "dot".into(), t_s: vec![1.0], values: vec![0.0] }] },
        Panel { title: "empty".into(), y_label: "v".into(), traces: vec![] },
    ];
    let p = out.dir.join("edge.png");
    time_series_grid(&p, "edge cases", &panels, 2, &[]).unwrap();
    assert_png(&p);
    // All samples at one instant: the time axis is padded.
    let instant = vec![Panel { title: "instant".into(), y_label: "v".into(), traces: vec![Trace { name: "x".into(), t_s: vec![0.5, 0.5], values: vec![1.0, 2.0] }] }];
    time_series_grid(&out.dir.join("instant.png"), "instant", &instant, 1, &[(0.0, 1.0)]).unwrap();

    let p = out.dir.join("empty.png");
    assert_empty(time_series_grid(&p, "t", &[], 6, &[]));
    let nan = vec![Panel { title: "nan".into(), y_label: "v".into(), traces: vec![Trace { name: "nan".into(), t_s: vec![0.0, 1.0], values: vec![f64::NAN, f64::NAN] }] }];
    assert_empty(time_series_grid(&p, "t", &nan, 6, &[(0.0, 1.0)]));
    let p = missing_dir_target(&out.dir, "ts.svg");
    assert_draw_error(time_series_grid(&p, "t", &joint_panels(), 6, &[]), &p);
}

// --- bar_chart ---------------------------------------------------------------------------

fn models() -> Vec<String> {
    vec!["LSTM".into(), "TCN".into(), "Transformer".into()]
}

fn f1_groups() -> Vec<BarGroup> {
    ["cut detection", "contact", "wood type", "saw wear"]
        .iter()
        .enumerate()
        .map(|(i, c)| BarGroup { category: c.to_string(), values: (0..3).map(|j| 0.55 + 0.1 * j as f64 + 0.05 * i as f64).collect() })
        .collect()
}

#[test]
fn bar_chart_png_and_svg() {
    let out = out_dir("bar_chart");
    let groups = f1_groups();
    check_deterministic(&out.dir, "png", |p| bar_chart(p, "F1 per task", "F1", &models(), &groups));
    check_deterministic(&out.dir, "svg", |p| bar_chart(p, "F1 per task", "F1", &models(), &groups));
}

#[test]
fn bar_chart_edge_cases() {
    let out = out_dir("bar_chart_edge");
    // NaN values, negative values, missing names, ragged value lists.
    let mut groups = f1_groups();
    groups[0].values[1] = f64::NAN;
    groups[1].values[0] = -0.3;
    groups[2].values.push(0.4);
    groups[3].values.truncate(1);
    let p = out.dir.join("odd.png");
    bar_chart(&p, "odd", "score", &models()[..2], &groups).unwrap();
    assert_png(&p);
    // All zero.
    let zeros = vec![BarGroup { category: "zero".into(), values: vec![0.0, 0.0] }];
    bar_chart(&out.dir.join("zeros.png"), "zeros", "v", &models(), &zeros).unwrap();
    // Long category names and many categories: vertical labels.
    let long: Vec<BarGroup> = (0..12).map(|i| BarGroup { category: format!("a rather long task name number {i}"), values: vec![0.1 * i as f64, 0.05 * i as f64] }).collect();
    let p = out.dir.join("long.png");
    bar_chart(&p, "long names", "F1", &models()[..2], &long).unwrap();
    assert_png(&p);

    let p = out.dir.join("empty.png");
    assert_empty(bar_chart(&p, "t", "v", &models(), &[]));
    let nan = vec![BarGroup { category: "nan".into(), values: vec![f64::NAN] }];
    assert_empty(bar_chart(&p, "t", "v", &models(), &nan));
    let no_values = vec![BarGroup { category: "none".into(), values: vec![] }];
    assert_empty(bar_chart(&p, "t", "v", &models(), &no_values));
    let p = missing_dir_target(&out.dir, "bars.png");
    assert_draw_error(bar_chart(&p, "t", "v", &models(), &f1_groups()), &p);
}

#[test]
fn errors_display_the_path() {
    let e = PlotError::Empty { path: PathBuf::from("plots/x.png"), what: "no series".into() };
    assert_eq!(e.to_string(), "nothing to plot in plots/x.png: no series");
    let e = PlotError::Draw { path: PathBuf::from("plots/x.png"), message: "boom".into() };
    assert_eq!(e.to_string(), "cannot draw plots/x.png: boom");
}

// ---------------------------------------------------------------------------------------
// Content: what is drawn, not only that a valid file was written
// ---------------------------------------------------------------------------------------

/// Every `<tag ...>` element of an SVG as its attribute map.
fn svg_elements(svg: &str, tag: &str) -> Vec<std::collections::BTreeMap<String, String>> {
    let open = format!("<{tag} ");
    svg.split(&open)
        .skip(1)
        .map(|rest| {
            let body = &rest[..rest.find('>').unwrap_or(rest.len())];
            body.split("\" ").filter_map(|kv| kv.split_once("=\"")).map(|(k, v)| (k.trim().to_string(), v.trim_end_matches(['"', '/']).trim_end_matches('"').to_string())).collect()
        })
        .collect()
}

fn polyline_points(e: &std::collections::BTreeMap<String, String>) -> Vec<(f64, f64)> {
    e["points"].split_whitespace().filter_map(|p| p.split_once(',')).map(|(x, y)| (x.parse().unwrap(), y.parse().unwrap())).collect()
}

#[test]
fn a_line_chart_draws_every_point_of_the_series_across_the_plot_area() {
    let out = out_dir("content_line");
    let n = 21;
    let draw = |name: &str, f: &dyn Fn(f64) -> f64| {
        let chart =
            LineChart { title: "t".into(), x_label: "x".into(), y_label: "y".into(), series: vec![Series { name: "s".into(), points: curve(n, f), errors: vec![] }], log_y: false, y_range: None };
        let p = out.dir.join(name);
        line_chart(&p, &chart).unwrap();
        std::fs::read_to_string(&p).unwrap()
    };
    // The series' polyline is the one with n points (the legend swatch has two).
    let series_line = |svg: &str| -> Vec<(f64, f64)> {
        let lines: Vec<Vec<(f64, f64)>> = svg_elements(svg, "polyline").iter().map(polyline_points).filter(|p| p.len() == n).collect();
        assert_eq!(lines.len(), 1, "expected one polyline of {n} points");
        lines.into_iter().next().unwrap()
    };
    let rising = series_line(&draw("rising.svg", &|x| 2.0 * x));
    assert!(rising.windows(2).all(|w| w[1].0 > w[0].0), "x must increase along the series");
    assert!(rising.windows(2).all(|w| w[1].1 < w[0].1), "a rising series goes up the image (SVG y decreases)");
    let (x_span, y_span) = (rising[n - 1].0 - rising[0].0, rising[0].1 - rising[n - 1].1);
    assert!(x_span > 0.6 * 900.0 && y_span > 0.5 * 600.0, "the series fills the plot area: spans {x_span} × {y_span} px of 900 × 600");
    // Equal steps in x are equal steps in pixels (a linear axis).
    let dx: Vec<f64> = rising.windows(2).map(|w| w[1].0 - w[0].0).collect();
    assert!(dx.iter().all(|d| (d - dx[0]).abs() <= 1.0), "{dx:?}");
    // A V-shaped series has its lowest drawn point at its minimum, and autoscaling makes a
    // series 1000× larger draw the same shape.
    let v = series_line(&draw("v.svg", &|x| (x - 10.0).abs()));
    let lowest = v.iter().enumerate().max_by(|a, b| a.1 .1.total_cmp(&b.1 .1)).unwrap().0;
    assert_eq!(lowest, 10);
    let big = series_line(&draw("v_big.svg", &|x| 1000.0 * (x - 10.0).abs()));
    for (a, b) in v.iter().zip(&big) {
        assert!((a.1 - b.1).abs() <= 1.0, "autoscaled shapes differ: {a:?} vs {b:?}");
    }
}

#[test]
fn bar_heights_are_proportional_to_the_values_from_a_zero_baseline() {
    let out = out_dir("content_bars");
    let p = out.dir.join("bars.svg");
    let groups: Vec<BarGroup> = [1.0, 2.0, 4.0].iter().enumerate().map(|(i, &v)| BarGroup { category: format!("g{i}"), values: vec![v] }).collect();
    bar_chart(&p, "bars", "value", &["only".to_string()], &groups).unwrap();
    let svg = std::fs::read_to_string(&p).unwrap();
    // Filled rectangles in the first series colour (#1F77B4): the three bars and the legend swatch.
    let rects = svg_elements(&svg, "rect");
    let mut bars: Vec<(f64, f64, f64)> = rects
        .iter()
        .filter(|r| r.get("fill").map(String::as_str) == Some("#1F77B4"))
        .map(|r| (r["x"].parse().unwrap(), r["y"].parse::<f64>().unwrap(), r["height"].parse().unwrap()))
        .filter(|b: &(f64, f64, f64)| b.2 > 20.0)
        .collect();
    bars.sort_by(|a, b| a.0.total_cmp(&b.0));
    assert_eq!(bars.len(), 3, "three bars expected, found {bars:?}");
    let h: Vec<f64> = bars.iter().map(|b| b.2).collect();
    assert!((h[1] / h[0] - 2.0).abs() < 0.05 && (h[2] / h[0] - 4.0).abs() < 0.05, "heights {h:?} are not 1:2:4");
    // Every bar stands on the same baseline.
    let bottoms: Vec<f64> = bars.iter().map(|b| b.1 + b.2).collect();
    assert!(bottoms.iter().all(|b| (b - bottoms[0]).abs() <= 1.0), "{bottoms:?}");
}

#[test]
fn error_bars_are_vertical_segments_spanning_their_interval_and_widen_the_axis() {
    let out = out_dir("content_error_bars");
    let n = 5;
    let points = curve(n, |x| x);
    // Bars of half-width 1 around every point, the last one reaching far above the line.
    let mut errors: Vec<(f64, f64, f64)> = points.iter().map(|&(x, y)| (x, y - 1.0, y + 1.0)).collect();
    errors[n - 1].2 = 40.0;
    let chart = LineChart { title: "t".into(), x_label: "x".into(), y_label: "y".into(), series: vec![Series { name: "s".into(), points: points.clone(), errors }], log_y: false, y_range: None };
    let p = out.dir.join("bars.svg");
    line_chart(&p, &chart).unwrap();
    let svg = std::fs::read_to_string(&p).unwrap();
    // Polylines in the series colour (#1F77B4): the line, the legend swatch, the bars.
    let in_colour = |svg: &str| -> Vec<Vec<(f64, f64)>> { svg_elements(svg, "polyline").iter().filter(|e| e.get("stroke").map(String::as_str) == Some("#1F77B4")).map(polyline_points).collect() };
    let polys = in_colour(&svg);
    let line = polys.iter().find(|p| p.len() == n).expect("the series line");
    // Two-point vertical segments at the series' x positions: the error bars.
    let bars: Vec<&Vec<(f64, f64)>> = polys.iter().filter(|p| p.len() == 2 && (p[0].0 - p[1].0).abs() < 0.5 && (p[0].1 - p[1].1).abs() > 1.0).collect();
    assert_eq!(bars.len(), n, "one bar per point");
    for (bar, pt) in bars.iter().zip(line) {
        assert!((bar[0].0 - pt.0).abs() < 1.0, "bar at the point's x");
        let (top, bottom) = (bar[0].1.min(bar[1].1), bar[0].1.max(bar[1].1));
        assert!(top < pt.1 && pt.1 < bottom, "the bar spans its point");
    }
    // The last bar's top (y = 40, the data's maximum) sets the axis: the line's own top point
    // (y = 4) sits near the bottom tenth of the drawn range, not at the top.
    let last = bars[n - 1];
    let (bar_top, line_top) = (last[0].1.min(last[1].1), line[n - 1].1);
    assert!(line_top - bar_top > 0.6 * 600.0 * 0.7, "bar top {bar_top} px vs line top {line_top} px");
    // Without bars the same line fills the height.
    let plain = LineChart { series: vec![Series { name: "s".into(), points, errors: vec![] }], ..chart };
    let q = out.dir.join("plain.svg");
    line_chart(&q, &plain).unwrap();
    let polys = in_colour(&std::fs::read_to_string(&q).unwrap());
    assert_eq!(polys.iter().filter(|p| p.len() == 2 && (p[0].0 - p[1].0).abs() < 0.5 && (p[0].1 - p[1].1).abs() > 1.0).count(), 0);
}
