//! Pictures of one episode like the paper's figures (planner-spec 8.2): per-frame views in the
//! scene frame and in the ego frame (PNG frames and animated GIFs), the sensor readings against
//! the truth, and box plots of the measurement errors and of ε.

use crate::drawing::{err, register_font, tick_decimals, tick_label, DrawError, FONT, TICKS};
use crate::episode::{Episode, FrameRecord, PlanningMode};
use crate::geometry::{BoxSize, OrientedBox, Pose2};
use crate::planner::Path as PlanPath;
use crate::road::{Road, Spline2d, WaypointFilter};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

mod overview;
pub use overview::episode_overview;

/// matplotlib's default colour cycle, as the published plots use for the per-lane bests.
const LANE_COLOURS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];
const PREDICTION_INDICES: [usize; 5] = [1, 11, 21, 31, 41];
/// Pixel size of the per-frame views, and the height/width ratio of their plotting area (so
/// that a metre is as long across as up).
const VIEW_SIZE: (u32, u32) = (900, 480);
const VIEW_ASPECT: f64 = 0.47;

/// A view window of `x_span` [m] from `x_from` ahead of `centre`, its height fitted to the road
/// (every point of `road` inside the window, 2 m margin) but never below `aspect` × the width so
/// that boxes keep their shape; a window taller than that grows wider to keep the aspect.
fn fitted_window(
    road: &[(f64, f64)],
    centre: (f64, f64),
    x_from: f64,
    x_span: f64,
    aspect: f64,
) -> ((f64, f64), (f64, f64)) {
    let (x0, x1) = (centre.0 + x_from, centre.0 + x_from + x_span);
    let (mut lo, mut hi) = (centre.1, centre.1);
    for &(x, y) in road {
        if x >= x0 && x <= x1 {
            lo = lo.min(y);
            hi = hi.max(y);
        }
    }
    let (lo, hi) = (lo - 2.0, hi + 2.0);
    let span_y = (hi - lo).max(x_span * aspect);
    let mid = 0.5 * (lo + hi);
    let extra = span_y / aspect - x_span;
    (
        (x0 - 0.2 * extra, x1 + 0.8 * extra),
        (mid - 0.5 * span_y, mid + 0.5 * span_y),
    )
}

/// Boundary lines of the road sampled every metre, in G.
fn boundary_lines(road: &Road) -> Vec<Vec<(f64, f64)>> {
    let mut lines = Vec::new();
    let mut add = |points: &[[f64; 2]]| {
        if let Ok(sp) = Spline2d::new(points, WaypointFilter::DedupeOnly) {
            let mut s = sp.s_start();
            let mut line = Vec::new();
            while s <= sp.s_end() {
                let (x, y) = sp.position(s);
                line.push((x, y));
                s += 1.0;
            }
            lines.push(line);
        }
    };
    if let Some(first) = road.lanes.first() {
        add(&first.left_boundary_world);
    }
    for lane in &road.lanes {
        add(&lane.right_boundary_world);
    }
    lines
}

fn polygon(b: &OrientedBox) -> Vec<(f64, f64)> {
    let mut p: Vec<(f64, f64)> = b.corners().iter().map(|c| (c.x, c.y)).collect();
    p.push(p[0]);
    p
}

/// A path of the planning frame expressed in the view frame: `to_view` maps planning-frame
/// points.
fn path_points(path: &PlanPath, to_view: &dyn Fn(f64, f64) -> (f64, f64)) -> Vec<(f64, f64)> {
    path.x.iter().zip(&path.y).map(|(&x, &y)| to_view(x, y)).collect()
}

struct View<'a> {
    rec: &'a FrameRecord,
    lines: &'a [Vec<(f64, f64)>],
    /// Maps a point in G to the view frame.
    from_world: &'a dyn Fn(f64, f64) -> (f64, f64),
    /// Maps a point in the planning frame to the view frame.
    from_plan: &'a dyn Fn(f64, f64) -> (f64, f64),
    x_range: (f64, f64),
    y_range: (f64, f64),
    title: String,
    /// Axis descriptions (quantity, unit and frame).
    x_desc: &'static str,
    y_desc: &'static str,
    /// Draw the planner's believed ego pose (the start state) and the candidates.
    ego_view: bool,
}

/// Splits a polyline into the runs of points inside the window (plotters clamps points outside
/// the plotting area to its border, which would draw spurious strokes along the edges).
fn clip(points: Vec<(f64, f64)>, x: (f64, f64), y: (f64, f64)) -> Vec<Vec<(f64, f64)>> {
    let inside = |p: &(f64, f64)| p.0 >= x.0 && p.0 <= x.1 && p.1 >= y.0 && p.1 <= y.1;
    let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut run: Vec<(f64, f64)> = Vec::new();
    for p in points {
        if inside(&p) {
            run.push(p);
        } else if !run.is_empty() {
            runs.push(std::mem::take(&mut run));
        }
    }
    if !run.is_empty() {
        runs.push(run);
    }
    runs
}

fn draw_view<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, v: &View<'_>) -> Result<(), DrawError> {
    area.fill(&WHITE).map_err(err)?;
    let mut chart = ChartBuilder::on(area)
        .caption(&v.title, (FONT, 15))
        .margin(8)
        .x_label_area_size(40)
        .y_label_area_size(52)
        .build_cartesian_2d(v.x_range.0..v.x_range.1, v.y_range.0..v.y_range.1)
        .map_err(err)?;
    draw_mesh(&mut chart, v.x_range, v.y_range, (v.x_desc, v.y_desc), true)?;
    let (xr, yr) = (v.x_range, v.y_range);
    let plot = chart.plotting_area();
    let line = |points: Vec<(f64, f64)>, style: ShapeStyle| -> Result<(), DrawError> {
        for run in clip(points, xr, yr) {
            plot.draw(&PathElement::new(run, style)).map_err(err)?;
        }
        Ok(())
    };
    for l in v.lines {
        line(
            l.iter().map(|&(x, y)| (v.from_world)(x, y)).collect(),
            BLACK.stroke_width(1),
        )?;
    }
    let rec = v.rec;
    for ob in &rec.obstacles {
        let to_view_box = |p: &Pose2, c: f64| {
            let b = OrientedBox::from_rear_pose(p, ob.size, c);
            polygon(&b)
                .into_iter()
                .map(|(x, y)| (v.from_world)(x, y))
                .collect::<Vec<_>>()
        };
        line(to_view_box(&ob.pose, ob.clearance), BLUE.stroke_width(2))?;
        for &i in &PREDICTION_INDICES {
            if let Some(p) = ob.predicted.get(i).filter(|p| p.is_finite()) {
                line(to_view_box(p, ob.clearance), BLUE.mix(0.35).stroke_width(1))?;
            }
        }
    }
    if v.ego_view {
        for c in &rec.candidates {
            line(
                path_points(c, v.from_plan),
                RGBColor(120, 150, 230).mix(0.6).stroke_width(1),
            )?;
        }
    }
    for (lane, best) in rec.lane_paths.iter().enumerate() {
        if let Some(p) = best {
            let colour = LANE_COLOURS[lane % LANE_COLOURS.len()];
            line(path_points(p, v.from_plan), colour.stroke_width(2))?;
        }
    }
    if let Some(Some(chosen)) = rec.lane_paths.get(rec.lane_id) {
        let pts = path_points(chosen, v.from_plan);
        line(pts.clone(), RED.stroke_width(1))?;
        for p in clip(pts, xr, yr).into_iter().flatten() {
            plot.draw(&Circle::new(p, 2, RED.filled())).map_err(err)?;
        }
    }
    // The true ego box, and in the ego view the planner's belief (the start state, at ε).
    let ego = BoxSize {
        length: crate::geometry::EGO_SIZE.length,
        width: crate::geometry::EGO_SIZE.width,
    };
    let truth_box = OrientedBox::from_rear_pose(&rec.truth.pose, ego, 0.0);
    line(
        polygon(&truth_box)
            .into_iter()
            .map(|(x, y)| (v.from_world)(x, y))
            .collect(),
        GREEN.stroke_width(2),
    )?;
    let rear = (v.from_world)(rec.truth.pose.x, rec.truth.pose.y);
    plot.draw(&Circle::new(rear, 3, GREEN.filled())).map_err(err)?;
    if v.ego_view {
        let belief = OrientedBox::from_rear_pose(&rec.init.pose, ego, 0.0);
        line(
            polygon(&belief).into_iter().map(|(x, y)| (v.from_plan)(x, y)).collect(),
            RGBColor(0, 100, 0).stroke_width(1),
        )?;
    }
    let lanes = rec.lane_paths.len().max(1);
    legend(&mut chart, v.ego_view, lanes)
}

/// The mesh of a chart in metres or seconds: `TICKS` labels per axis with decimals that never
/// repeat a label, the axis descriptions, and (with `light_lines`) white minor lines.
fn draw_mesh<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<
        'a,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    x_range: (f64, f64),
    y_range: (f64, f64),
    (x_desc, y_desc): (&str, &str),
    light_lines: bool,
) -> Result<(), DrawError> {
    let (dx, dy) = (
        tick_decimals(x_range.0, x_range.1, TICKS),
        tick_decimals(y_range.0, y_range.1, TICKS),
    );
    let x_fmt = |x: &f64| tick_label(*x, dx);
    let y_fmt = |y: &f64| tick_label(*y, dy);
    let mut mesh = chart.configure_mesh();
    if light_lines {
        mesh.light_line_style(WHITE);
    }
    mesh.x_labels(TICKS)
        .y_labels(TICKS)
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .label_style((FONT, 11))
        .axis_desc_style((FONT, 12))
        .draw()
        .map_err(err)
}

/// Draws one view as its own PNG and as the next frame of its GIF.
fn draw_frame<DB: DrawingBackend>(view: &View<'_>, png: &Path, gif: &DrawingArea<DB, Shift>) -> Result<(), DrawError> {
    {
        let area = BitMapBackend::new(png, VIEW_SIZE).into_drawing_area();
        draw_view(&area, view).map_err(|e| DrawError::In {
            path: png.display().to_string(),
            error: Box::new(e),
        })?;
        area.present().map_err(err)?;
    }
    draw_view(gif, view)?;
    gif.present().map_err(err)
}

/// The legend of an episode view: what each colour means.
fn legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<
        'a,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    ego_view: bool,
    lanes: usize,
) -> Result<(), DrawError> {
    let mut entries: Vec<(String, ShapeStyle)> = vec![
        ("ego (true box)".into(), GREEN.stroke_width(2)),
        ("obstacles".into(), BLUE.stroke_width(2)),
        ("predicted obstacles".into(), BLUE.mix(0.35).stroke_width(1)),
        ("chosen path".into(), RED.stroke_width(2)),
    ];
    for lane in 0..lanes {
        entries.push((
            format!("best path, lane {lane}"),
            LANE_COLOURS[lane % LANE_COLOURS.len()].stroke_width(2),
        ));
    }
    if ego_view {
        entries.push(("candidates".into(), RGBColor(120, 150, 230).mix(0.6).stroke_width(1)));
        entries.push((
            "planner's start state (at ε)".into(),
            RGBColor(0, 100, 0).stroke_width(1),
        ));
    }
    draw_legend(chart, entries, SeriesLabelPosition::UpperRight, 10)
}

/// A legend box of line samples, one per (label, style), for charts in metres.
fn draw_legend<'a, DB: DrawingBackend + 'a, S: Into<String>>(
    chart: &mut ChartContext<
        'a,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    entries: impl IntoIterator<Item = (S, ShapeStyle)>,
    position: SeriesLabelPosition,
    font_size: u32,
) -> Result<(), DrawError> {
    for (label, style) in entries {
        chart
            .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())
            .map_err(err)?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], style));
    }
    chart
        .configure_series_labels()
        .position(position)
        .label_font((FONT, font_size))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)
}

/// What one rendering produced.
#[derive(Debug, Clone, Default)]
pub struct Rendered {
    pub files: Vec<PathBuf>,
}

/// Draws the episode into `dir`: `frames/world/NNNN.png`, `frames/ego/NNNN.png`, `world.gif`,
/// `ego.gif`, `sensors.png` and `errors_box.png`. The episode must have been run with
/// `collect_candidates` (lane paths, candidates and obstacles recorded).
pub fn render_episode(
    dir: &Path,
    ep: &Episode,
    road: &Road,
    mode: PlanningMode,
    name: &str,
) -> Result<Rendered, DrawError> {
    register_font()?;
    let mut out = Rendered::default();
    let world_dir = dir.join("frames/world");
    let ego_dir = dir.join("frames/ego");
    for d in [&world_dir, &ego_dir] {
        crate::drawing::io(std::fs::create_dir_all(d), || format!("creating {}", d.display()))?;
    }
    let lines = boundary_lines(road);
    let world_gif = dir.join("world.gif");
    let ego_gif = dir.join("ego.gif");
    let road_points: Vec<(f64, f64)> = lines.iter().flatten().copied().collect();
    let gif_world = BitMapBackend::gif(&world_gif, VIEW_SIZE, 100)
        .map_err(err)?
        .into_drawing_area();
    let gif_ego = BitMapBackend::gif(&ego_gif, VIEW_SIZE, 100)
        .map_err(err)?
        .into_drawing_area();
    for rec in &ep.records {
        let truth = rec.truth.pose;
        let local = mode == PlanningMode::Local;
        let world_id = |x: f64, y: f64| (x, y);
        let plan_to_world = move |x: f64, y: f64| {
            if local {
                let p = Pose2::new(x, y, 0.0).to_global(&truth);
                (p.x, p.y)
            } else {
                (x, y)
            }
        };
        let title = format!(
            "{name}: t = {:.1} s, v = {:.2} m/s, {} lane {}",
            rec.t,
            rec.truth.twist.vx,
            rec.mode.label(),
            rec.lane_id
        );
        let world_window = fitted_window(&road_points, (truth.x, truth.y), -10.0, 60.0, VIEW_ASPECT);
        let world = View {
            rec,
            lines: &lines,
            from_world: &world_id,
            from_plan: &plan_to_world,
            x_range: world_window.0,
            y_range: world_window.1,
            title: title.clone(),
            x_desc: "x [m] (scene frame G)",
            y_desc: "y [m] (scene frame G)",
            ego_view: false,
        };
        draw_frame(&world, &world_dir.join(format!("{:04}.png", rec.frame)), &gif_world)?;
        let world_to_ego = move |x: f64, y: f64| {
            if local {
                Pose2::point_to_local(x, y, &truth)
            } else {
                (x, y)
            }
        };
        let plan_id = move |x: f64, y: f64| {
            if local {
                (x, y)
            } else {
                Pose2::point_to_local(x, y, &truth)
            }
        };
        let (x0, y0) = if local {
            (rec.init.pose.x, rec.init.pose.y)
        } else {
            (0.0, 0.0)
        };
        let road_ego: Vec<(f64, f64)> = road_points.iter().map(|&(x, y)| world_to_ego(x, y)).collect();
        let ego_window = fitted_window(&road_ego, (x0, y0), -10.0, 60.0, VIEW_ASPECT);
        let ego = View {
            rec,
            lines: &lines,
            from_world: &world_to_ego,
            from_plan: &plan_id,
            x_range: ego_window.0,
            y_range: ego_window.1,
            title: format!("{title} (ego frame)"),
            x_desc: "x [m] (ego frame, forward)",
            y_desc: "y [m] (ego frame, left)",
            ego_view: true,
        };
        draw_frame(&ego, &ego_dir.join(format!("{:04}.png", rec.frame)), &gif_ego)?;
    }
    out.files.extend([world_gif, ego_gif]);
    out.files.push(sensor_plot(dir, ep, name)?);
    out.files.push(error_boxes(dir, ep, name)?);
    Ok(out)
}

/// One time series of a plot: label, points (t [s], value), colour, drawn as crosses (else a line).
type Series<'a> = (&'a str, Vec<(f64, f64)>, RGBColor, bool);

fn series_chart<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    y_label: &str,
    t_max: f64,
    series: &[Series<'_>],
) -> Result<(), DrawError> {
    let values = series.iter().flat_map(|s| s.1.iter().map(|p| p.1));
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    let (lo, hi) = if lo.is_finite() && hi > lo {
        (lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo))
    } else {
        (lo - 1.0, lo + 1.0)
    };
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, 15))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..t_max.max(0.1), lo..hi)
        .map_err(err)?;
    draw_mesh(
        &mut chart,
        (0.0, t_max.max(0.1)),
        (lo, hi),
        ("time t [s]", y_label),
        false,
    )?;
    for (label, pts, colour, crosses) in series {
        let c = *colour;
        if *crosses {
            chart
                .draw_series(pts.iter().map(|&p| Cross::new(p, 3, c.stroke_width(1))))
                .map_err(err)?
                .label(*label)
                .legend(move |(x, y)| Cross::new((x, y), 3, c));
        } else {
            chart
                .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
                .map_err(err)?
                .label(*label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], c));
        }
    }
    chart
        .configure_series_labels()
        .label_font((FONT, 11))
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    Ok(())
}

/// The paper's sensor-reading figure: measured vs true speed and yaw rate, and their errors.
fn sensor_plot(dir: &Path, ep: &Episode, name: &str) -> Result<PathBuf, DrawError> {
    let path = dir.join("sensors.png");
    let area = BitMapBackend::new(&path, (1100, 760)).into_drawing_area();
    area.fill(&WHITE).map_err(err)?;
    let area = area
        .titled(&format!("{name}: sensor readings (frames >= 1)"), (FONT, 18))
        .map_err(err)?;
    let panels = area.split_evenly((2, 2));
    let recs: Vec<&FrameRecord> = ep.records.iter().skip(1).collect();
    let t_max = ep.records.last().map_or(1.0, |r| r.t);
    let pts = |f: &dyn Fn(&FrameRecord) -> f64| recs.iter().map(|r| (r.t, f(r))).collect::<Vec<_>>();
    series_chart(
        &panels[0],
        "speed",
        "speed [m/s]",
        t_max,
        &[
            ("measured", pts(&|r| r.step.reading.speed_meas), BLUE, true),
            ("true", pts(&|r| r.step.true_speed), RED, false),
        ],
    )?;
    series_chart(
        &panels[1],
        "yaw rate",
        "yaw rate [deg/s]",
        t_max,
        &[
            (
                "measured",
                pts(&|r| r.step.reading.yaw_rate_meas.to_degrees()),
                BLUE,
                true,
            ),
            ("true", pts(&|r| r.step.true_yaw_rate.to_degrees()), RED, false),
        ],
    )?;
    series_chart(
        &panels[2],
        "speed measurement error",
        "speed error [m/s]",
        t_max,
        &[("error", pts(&|r| r.step.reading.speed_error), BLUE, true)],
    )?;
    series_chart(
        &panels[3],
        "yaw-rate measurement error",
        "yaw-rate error [deg/s]",
        t_max,
        &[(
            "error",
            pts(&|r| r.step.reading.yaw_rate_error.to_degrees()),
            BLUE,
            true,
        )],
    )?;
    area.present().map_err(err)?;
    // The drawing areas borrow the path until the end of the function.
    Ok(path.clone())
}

/// The paper's error box plots: measurement errors and the pose-change errors ε (Δx, Δy, Δθ).
fn error_boxes(dir: &Path, ep: &Episode, name: &str) -> Result<PathBuf, DrawError> {
    let path = dir.join("errors_box.png");
    let area = BitMapBackend::new(&path, (1250, 460)).into_drawing_area();
    area.fill(&WHITE).map_err(err)?;
    let area = area
        .titled(
            &format!("{name}: measurement errors and pose-change estimation errors ε (frames >= 1)"),
            (FONT, 17),
        )
        .map_err(err)?;
    let recs: Vec<&FrameRecord> = ep.records.iter().skip(1).collect();
    let series: [(&str, &str, Vec<f64>); 5] = [
        (
            "speed error",
            "speed error [m/s]",
            recs.iter().map(|r| r.step.reading.speed_error).collect(),
        ),
        (
            "yaw-rate error",
            "yaw-rate error [deg/s]",
            recs.iter()
                .map(|r| r.step.reading.yaw_rate_error.to_degrees())
                .collect(),
        ),
        ("ε Δx", "ε Δx [m]", recs.iter().map(|r| r.eps.x).collect()),
        ("ε Δy", "ε Δy [m]", recs.iter().map(|r| r.eps.y).collect()),
        (
            "ε Δθ",
            "ε Δθ [deg]",
            recs.iter().map(|r| r.eps.yaw.to_degrees()).collect(),
        ),
    ];
    let panels = area.split_evenly((1, 5));
    for (panel, (title, unit, values)) in panels.iter().zip(series.iter()) {
        let values: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
        if values.is_empty() {
            continue;
        }
        let (lo, hi) = values
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
        let pad = if hi > lo { 0.1 * (hi - lo) } else { 1e-3 };
        let mut chart = ChartBuilder::on(panel)
            .caption(*title, (FONT, 14))
            .margin(10)
            .x_label_area_size(20)
            .y_label_area_size(72)
            .build_cartesian_2d(0.0..2.0, (lo - pad) as f32..(hi + pad) as f32)
            .map_err(err)?;
        // The axis is f32: its key points are plotters' f32 ones, which the f64 ones match to
        // well within a tenth of a step.
        let decimals = tick_decimals((lo - pad) as f32 as f64, (hi + pad) as f32 as f64, 8);
        chart
            .configure_mesh()
            .disable_x_mesh()
            .disable_x_axis()
            .y_desc(*unit)
            .y_labels(8)
            .y_label_formatter(&|y| tick_label(*y as f64, decimals))
            .label_style((FONT, 11))
            .axis_desc_style((FONT, 12))
            .draw()
            .map_err(err)?;
        let q = Quartiles::new(&values);
        chart
            .draw_series(std::iter::once(Boxplot::new_vertical(1.0, &q).width(40).style(BLUE)))
            .map_err(err)?;
        // Jittered points (x ~ 1 ± 0.2, deterministic).
        chart
            .draw_series(values.iter().enumerate().map(|(i, &v)| {
                let jitter = crate::stats::halton(i as u64 + 1, 2) * 0.4 - 0.2;
                Circle::new((1.0 + jitter, v as f32), 2, RED.mix(0.4).filled())
            }))
            .map_err(err)?;
    }
    area.present().map_err(err)?;
    // The drawing areas borrow the path until the end of the function.
    Ok(path.clone())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clip_splits_a_polyline_into_the_runs_inside_the_window() {
        let inside = [(0.5, 0.5), (0.6, 0.5)];
        let pts = vec![(2.0, 0.0), inside[0], inside[1], (5.0, 5.0), (6.0, 6.0), (0.1, 0.1)];
        assert_eq!(
            clip(pts, (0.0, 1.0), (0.0, 1.0)),
            vec![inside.to_vec(), vec![(0.1, 0.1)]]
        );
        assert!(clip(vec![(3.0, 3.0)], (0.0, 1.0), (0.0, 1.0)).is_empty());
    }

    #[test]
    fn tick_labels_never_repeat() {
        // errors_box.png printed -0.1 twice: ticks -0.12 and -0.08 on a 0.23 span at 1 decimal.
        for (lo, hi) in [
            (-0.13, 0.1),
            (-1.25, -0.69),
            (-0.0042, 0.0061),
            (0.0, 12.5),
            (-5.5, 5.1),
        ] {
            let d = tick_decimals(lo, hi, 8);
            use plotters::coord::ranged1d::Ranged;
            let pts = plotters::coord::types::RangedCoordf64::from(lo..hi).key_points(8);
            let labels: Vec<String> = pts.iter().map(|&v| tick_label(v, d)).collect();
            let mut unique = labels.clone();
            unique.dedup();
            assert_eq!(labels, unique, "{lo}..{hi}");
        }
        assert_eq!(tick_decimals(-1.25, -0.69, 8), 1);
        assert_eq!(tick_label(-0.0001, 2), "0.00");
    }
}
