//! `graphopt plot`: pictures, as SVG.
//!
//! - A **map** of a graph: the trajectory (odometry, i.e. edges between poses with consecutive
//!   file ids, drawn as one polyline per unbroken chain), loop closures (every other pose–pose
//!   edge), the poses (one dot each, up to [`MAX_POSE_DOTS`]) and landmarks (triangles), in
//!   metres, with equal scales on both axes. 2D graphs are drawn as they are; 3D graphs are
//!   projected on a plane (top-down `xy` by default). Given an optimized graph too, the initial
//!   estimate is drawn in grey beneath it.
//! - A **convergence** plot: chi2 per iteration on a log scale, from an `optimize --stats` file.
//!
//! The SVG is rendered in memory by `plotters` (SVG backend only: text is SVG `<text>`, no
//! font library is involved) and written atomically, so a failed write leaves any existing
//! file untouched.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use graphopt_problem::types::{
    VertexPointXY, VertexPointXYZ, VertexSE2, VertexSE3, VertexSE3Expmap,
};
use graphopt_problem::write_atomic;
use graphopt_problem::G2oGraph;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{Failure, EXIT_INPUT, EXIT_OUTPUT};

/// Poses are drawn as dots only up to this many (beyond, the trajectory line says enough and
/// the file would grow large).
pub const MAX_POSE_DOTS: usize = 5000;

/// The initial estimate, when drawn beneath the optimized graph.
const BEFORE: RGBColor = RGBColor(160, 160, 160);
/// The trajectory and poses of the graph drawn on top (SVG `#1F77B4`; tests count these dots).
const TRAJECTORY: RGBColor = RGBColor(31, 119, 180);
/// Loop closures.
const CLOSURE: RGBColor = RGBColor(214, 39, 40);
/// Landmarks.
const LANDMARK: RGBColor = RGBColor(44, 160, 44);

/// The picture's width in pixels; the height follows the map's aspect ratio.
const WIDTH: u32 = 1000;
const TITLE_HEIGHT: u32 = 40;
const MARGIN: u32 = 15;
const X_LABELS: u32 = 45;
const Y_LABELS: u32 = 70;

/// The plane a 3D graph is projected on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Projection {
    /// Top-down: x to the right, y up.
    Xy,
    /// Side view: x to the right, z up.
    Xz,
    /// Side view: y to the right, z up.
    Yz,
}

impl Projection {
    fn project(self, p: [f64; 3]) -> [f64; 2] {
        match self {
            Self::Xy => [p[0], p[1]],
            Self::Xz => [p[0], p[2]],
            Self::Yz => [p[1], p[2]],
        }
    }

    fn axes(self) -> (&'static str, &'static str) {
        match self {
            Self::Xy => ("x [m]", "y [m]"),
            Self::Xz => ("x [m]", "z [m]"),
            Self::Yz => ("y [m]", "z [m]"),
        }
    }
}

/// Arguments of `graphopt plot`.
#[derive(clap::Args)]
pub struct Args {
    /// Graph to draw (g2o): the initial estimate, or the only graph drawn.
    #[arg(required_unless_present = "stats", conflicts_with = "stats")]
    input: Option<PathBuf>,
    /// The optimized graph (g2o), drawn over INPUT, which is then shown in grey.
    #[arg(long, value_name = "OPTIMIZED", requires = "input")]
    after: Option<PathBuf>,
    /// Instead of a map, plot chi2 per iteration (log scale) from an `optimize --stats` file.
    #[arg(long, value_name = "STATS_JSON")]
    stats: Option<PathBuf>,
    /// The SVG file to write.
    #[arg(short = 'o', long)]
    output: PathBuf,
    /// The plane a 3D graph is drawn on: xy (top-down), xz or yz. 2D graphs are drawn as they are.
    #[arg(long, value_enum, default_value_t = Projection::Xy)]
    projection: Projection,
}

/// What a map shows of one graph: positions projected on a plane, in metres.
pub struct MapView {
    /// Poses in file-id order: file id and position.
    poses: Vec<(i64, [f64; 2])>,
    /// Landmark positions.
    landmarks: Vec<[f64; 2]>,
    /// Maximal chains of odometry edges, each drawn as one polyline.
    chains: Vec<Vec<[f64; 2]>>,
    /// Odometry edges.
    odometry: usize,
    /// Loop closures: pose–pose edges that are not odometry.
    closures: Vec<([f64; 2], [f64; 2])>,
    /// The poses a loop closure touches, each once (ringed: after optimization most closures
    /// join poses at the same place, and their lines have no length).
    closure_poses: Vec<[f64; 2]>,
    /// Whether any vertex is 3D.
    three_d: bool,
    /// The axis names.
    axes: (&'static str, &'static str),
}

enum Kind {
    Pose,
    Landmark,
}

/// Position and kind of vertex `index` of `g`, for the vertex types a map knows.
fn locate(g: &G2oGraph, index: usize) -> Option<(Kind, [f64; 3], bool)> {
    let graph = &g.graph;
    let any = graph.any_vertex(index)?;
    if let Some(h) = graph.typed::<VertexSE2>(any) {
        let t = graph.vertex(h).0.t;
        return Some((Kind::Pose, [t.x, t.y, 0.0], false));
    }
    if let Some(h) = graph.typed::<VertexPointXY>(any) {
        let p = graph.vertex(h).0;
        return Some((Kind::Landmark, [p.x, p.y, 0.0], false));
    }
    if let Some(h) = graph.typed::<VertexSE3>(any) {
        let t = graph.vertex(h).0.translation();
        return Some((Kind::Pose, [t.x, t.y, t.z], true));
    }
    if let Some(h) = graph.typed::<VertexSE3Expmap>(any) {
        // World-to-camera: the camera centre is the inverse's translation.
        let t = graph.vertex(h).0.inverse().translation();
        return Some((Kind::Pose, [t.x, t.y, t.z], true));
    }
    if let Some(h) = graph.typed::<VertexPointXYZ>(any) {
        let p = graph.vertex(h).0;
        return Some((Kind::Landmark, [p.x, p.y, p.z], true));
    }
    None
}

impl MapView {
    /// The map of `g` (its current estimates), 3D vertices projected with `projection`.
    /// Vertex types other than 2D/3D poses and points are left out.
    pub fn new(g: &G2oGraph, projection: Projection) -> Self {
        let n = g.graph.num_vertices();
        let mut three_d = false;
        let mut pos: Vec<Option<(bool, [f64; 3])>> = Vec::with_capacity(n);
        for i in 0..n {
            pos.push(locate(g, i).map(|(kind, p, is3)| {
                three_d |= is3;
                (matches!(kind, Kind::Pose), p)
            }));
        }
        let proj = |p: [f64; 3]| {
            if three_d {
                projection.project(p)
            } else {
                [p[0], p[1]]
            }
        };
        let mut poses = Vec::new();
        let mut landmarks = Vec::new();
        for (i, p) in pos.iter().enumerate() {
            match p {
                Some((true, p)) => poses.push((g.file_ids[i], proj(*p))),
                Some((false, p)) => landmarks.push(proj(*p)),
                None => {}
            }
        }
        poses.sort_by_key(|&(id, _)| id);
        let mut odometry_pairs = HashSet::new();
        let mut odometry = 0;
        let mut closures = Vec::new();
        let mut ringed = vec![false; n];
        for vs in g.graph.edge_vertex_lists() {
            let [a, b] = vs[..] else { continue };
            let (Some((true, pa)), Some((true, pb))) = (pos[a.index()], pos[b.index()]) else {
                continue;
            };
            let (ia, ib) = (g.file_ids[a.index()], g.file_ids[b.index()]);
            if ia.abs_diff(ib) == 1 {
                odometry += 1;
                odometry_pairs.insert(ia.min(ib));
            } else {
                closures.push((proj(pa), proj(pb)));
                ringed[a.index()] = true;
                ringed[b.index()] = true;
            }
        }
        let mut chains: Vec<Vec<[f64; 2]>> = Vec::new();
        let mut prev: Option<i64> = None;
        for &(id, p) in &poses {
            let linked = prev.is_some_and(|q| q + 1 == id && odometry_pairs.contains(&q));
            match chains.last_mut() {
                Some(chain) if linked => chain.push(p),
                _ => chains.push(vec![p]),
            }
            prev = Some(id);
        }
        chains.retain(|c| c.len() > 1);
        let closure_poses = (0..n)
            .filter(|&i| ringed[i])
            .filter_map(|i| pos[i].map(|(_, p)| proj(p)))
            .collect();
        let axes = if three_d {
            projection.axes()
        } else {
            Projection::Xy.axes()
        };
        Self {
            poses,
            landmarks,
            chains,
            odometry,
            closures,
            closure_poses,
            three_d,
            axes,
        }
    }

    fn points(&self) -> impl Iterator<Item = [f64; 2]> + '_ {
        self.poses
            .iter()
            .map(|&(_, p)| p)
            .chain(self.landmarks.iter().copied())
    }

    fn is_empty(&self) -> bool {
        self.poses.is_empty() && self.landmarks.is_empty()
    }

    /// One line describing what is drawn.
    fn describe(&self) -> String {
        let mut s = format!(
            "{}, {}, {}",
            count(self.poses.len(), "pose"),
            count(self.odometry, "odometry edge"),
            count(self.closures.len(), "loop closure")
        );
        if !self.landmarks.is_empty() {
            s.push_str(&format!(", {}", count(self.landmarks.len(), "landmark")));
        }
        s
    }
}

fn drawing_error<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> Failure {
    (EXIT_OUTPUT, format!("cannot draw the picture: {e}"))
}

/// Bounds of the points, padded by 5 % and at least 1 m wide in each direction.
fn bounds(points: impl Iterator<Item = [f64; 2]>) -> ([f64; 2], [f64; 2]) {
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for p in points.filter(|p| p[0].is_finite() && p[1].is_finite()) {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    if lo[0] > hi[0] {
        return ([-1.0, -1.0], [1.0, 1.0]);
    }
    for k in 0..2 {
        let pad = ((hi[k] - lo[k]) * 0.05).max(0.5);
        lo[k] -= pad;
        hi[k] += pad;
    }
    (lo, hi)
}

/// A tick label with as many decimals as the axis span needs, and no `-0`.
fn tick_label(v: f64, span: f64) -> String {
    let step = (span / 10.0).abs().max(1e-12);
    let decimals = (-step.log10().floor()).clamp(0.0, 12.0) as usize;
    let text = format!("{v:.decimals$}");
    match text.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        _ => text,
    }
}

/// `n thing` or `n things`.
fn count(n: usize, thing: &str) -> String {
    if n == 1 {
        format!("1 {thing}")
    } else {
        format!("{n} {thing}s")
    }
}

/// Renders the map of `main` (and of `before` beneath it, in grey) as an SVG document.
pub fn render_map(
    main: &MapView,
    before: Option<&MapView>,
    title: &str,
) -> Result<String, Failure> {
    if main.is_empty() {
        return Err((
            EXIT_INPUT,
            "nothing to draw: the graph has no 2D or 3D pose or point vertex".into(),
        ));
    }
    let (mut lo, mut hi) = bounds(main.points().chain(before.iter().flat_map(|b| b.points())));
    // Equal scales: choose the height from the aspect ratio (within limits), then widen the
    // shorter side so that a metre is as long across as up.
    let pw = f64::from(WIDTH - 2 * MARGIN - Y_LABELS);
    let (dx, dy) = (hi[0] - lo[0], hi[1] - lo[1]);
    let ph = (pw * dy / dx).clamp(0.45 * pw, 1.1 * pw).round();
    let scale = (dx / pw).max(dy / ph);
    for (k, pixels) in [(0, pw), (1, ph)] {
        let grow = (pixels * scale - (hi[k] - lo[k])) / 2.0;
        lo[k] -= grow;
        hi[k] += grow;
    }
    let height = ph as u32 + 2 * MARGIN + X_LABELS + TITLE_HEIGHT;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, height)).into_drawing_area();
        root.fill(&WHITE).map_err(drawing_error)?;
        let (top, body) = root.split_vertically(TITLE_HEIGHT);
        draw_title(&top, title)?;
        let mut chart = ChartBuilder::on(&body)
            .margin(MARGIN)
            .x_label_area_size(X_LABELS)
            .y_label_area_size(Y_LABELS)
            .build_cartesian_2d(lo[0]..hi[0], lo[1]..hi[1])
            .map_err(drawing_error)?;
        let x_label = |v: &f64| tick_label(*v, hi[0] - lo[0]);
        let y_label = |v: &f64| tick_label(*v, hi[1] - lo[1]);
        chart
            .configure_mesh()
            .x_desc(main.axes.0)
            .y_desc(main.axes.1)
            .x_label_formatter(&x_label)
            .y_label_formatter(&y_label)
            .bold_line_style(BLACK.mix(0.12))
            .light_line_style(BLACK.mix(0.04))
            .draw()
            .map_err(drawing_error)?;

        if let Some(b) = before {
            let style = BEFORE.stroke_width(1);
            for (k, chain) in b.chains.iter().enumerate() {
                let s = chart
                    .draw_series(LineSeries::new(chain.iter().map(|p| (p[0], p[1])), style))
                    .map_err(drawing_error)?;
                if k == 0 {
                    s.label("initial estimate").legend(legend_box(BEFORE));
                }
            }
            draw_landmarks(&mut chart, &b.landmarks, BEFORE, None)?;
        }
        let odometry_label = if before.is_some() {
            "optimized trajectory"
        } else {
            "trajectory (odometry)"
        };
        for (k, chain) in main.chains.iter().enumerate() {
            let s = chart
                .draw_series(LineSeries::new(
                    chain.iter().map(|p| (p[0], p[1])),
                    TRAJECTORY.stroke_width(2),
                ))
                .map_err(drawing_error)?;
            if k == 0 {
                s.label(odometry_label).legend(legend_box(TRAJECTORY));
            }
        }
        // Loop closures over the trajectory: after optimization most are short, and would
        // otherwise hide beneath it.
        let closure_style = CLOSURE.mix(0.5).stroke_width(1);
        let s =
            chart
                .draw_series(main.closures.iter().map(|(a, b)| {
                    PathElement::new(vec![(a[0], a[1]), (b[0], b[1])], closure_style)
                }))
                .map_err(drawing_error)?;
        if !main.closures.is_empty() {
            s.label(format!("loop closures ({})", main.closures.len()))
                .legend(legend_box(CLOSURE));
        }
        if main.poses.len() <= MAX_POSE_DOTS {
            chart
                .draw_series(
                    main.closure_poses
                        .iter()
                        .map(|p| Circle::new((p[0], p[1]), 5, CLOSURE.mix(0.8).stroke_width(1))),
                )
                .map_err(drawing_error)?;
            let s = chart
                .draw_series(
                    main.poses
                        .iter()
                        .map(|&(_, p)| Circle::new((p[0], p[1]), 2, TRAJECTORY.filled())),
                )
                .map_err(drawing_error)?;
            if main.chains.is_empty() && !main.poses.is_empty() {
                s.label("poses").legend(legend_box(TRAJECTORY));
            }
        }
        let label = format!("landmarks ({})", main.landmarks.len());
        draw_landmarks(&mut chart, &main.landmarks, LANDMARK, Some(label))?;
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .draw()
            .map_err(drawing_error)?;
        root.present().map_err(drawing_error)?;
    }
    Ok(svg)
}

type Chart<'a, 'b> = ChartContext<
    'a,
    SVGBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

fn draw_landmarks(
    chart: &mut Chart<'_, '_>,
    landmarks: &[[f64; 2]],
    color: RGBColor,
    label: Option<String>,
) -> Result<(), Failure> {
    if landmarks.is_empty() {
        return Ok(());
    }
    let s = chart
        .draw_series(
            landmarks
                .iter()
                .map(|p| TriangleMarker::new((p[0], p[1]), 5, color.filled())),
        )
        .map_err(drawing_error)?;
    if let Some(label) = label {
        s.label(label).legend(legend_box(color));
    }
    Ok(())
}

/// A legend icon: a small filled square (a `<rect>`, so it never counts as a pose or a line).
fn legend_box(color: RGBColor) -> impl Fn((i32, i32)) -> Rectangle<(i32, i32)> {
    move |(x, y)| Rectangle::new([(x, y - 4), (x + 14, y + 4)], color.filled())
}

fn draw_title(area: &DrawingArea<SVGBackend<'_>, Shift>, title: &str) -> Result<(), Failure> {
    let (w, h) = area.dim_in_pixel();
    let style = TextStyle::from(("sans-serif", 18).into_font())
        .color(&BLACK)
        .pos(plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Center,
            plotters::style::text_anchor::VPos::Center,
        ));
    area.draw_text(title, &style, (w as i32 / 2, h as i32 / 2 + 4))
        .map_err(drawing_error)
}

/// Renders chi2 per iteration on a log scale; `points` are (iteration, chi2, accepted).
pub fn render_chi2(points: &[(u64, f64, bool)], title: &str) -> Result<String, Failure> {
    let positive = points
        .iter()
        .map(|p| p.1)
        .filter(|c| c.is_finite() && *c > 0.0);
    let lo = positive.clone().fold(f64::INFINITY, f64::min);
    let hi = positive.fold(0.0, f64::max);
    // A chi2 of exactly 0 (noise-free data) cannot be drawn on a log scale: show it at the floor.
    let floor = if lo.is_finite() { lo / 10.0 } else { 1e-12 };
    let hi = if hi > 0.0 { hi } else { 1.0 };
    let shown: Vec<(u64, f64, bool)> = points
        .iter()
        .map(|&(i, c, a)| (i, if c.is_finite() && c > 0.0 { c } else { floor }, a))
        .collect();
    let last = points.iter().map(|p| p.0).max().unwrap_or(1).max(1);
    let (w, h) = (900u32, 560u32);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(drawing_error)?;
        let (top, body) = root.split_vertically(TITLE_HEIGHT);
        draw_title(&top, title)?;
        let mut chart = ChartBuilder::on(&body)
            .margin(MARGIN)
            .x_label_area_size(X_LABELS)
            .y_label_area_size(Y_LABELS + 10)
            .build_cartesian_2d(0u64..last, (floor * 0.7..hi * 1.5).log_scale())
            .map_err(drawing_error)?;
        chart
            .configure_mesh()
            .x_desc("iteration")
            .y_desc("chi2 (log scale)")
            .y_label_formatter(&|v| format!("{v:.1e}"))
            .bold_line_style(BLACK.mix(0.12))
            .light_line_style(BLACK.mix(0.04))
            .draw()
            .map_err(drawing_error)?;
        chart
            .draw_series(LineSeries::new(
                shown.iter().map(|&(i, c, _)| (i, c)),
                TRAJECTORY.stroke_width(2),
            ))
            .map_err(drawing_error)?
            .label("chi2")
            .legend(legend_box(TRAJECTORY));
        chart
            .draw_series(
                shown
                    .iter()
                    .filter(|p| p.2)
                    .map(|&(i, c, _)| Circle::new((i, c), 3, TRAJECTORY.filled())),
            )
            .map_err(drawing_error)?;
        let rejected = shown.iter().filter(|p| !p.2).count();
        let s = chart
            .draw_series(
                shown
                    .iter()
                    .filter(|p| !p.2)
                    .map(|&(i, c, _)| Circle::new((i, c), 4, CLOSURE.stroke_width(2))),
            )
            .map_err(drawing_error)?;
        if rejected > 0 {
            s.label(format!("rejected step ({rejected})"))
                .legend(legend_box(CLOSURE));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .draw()
            .map_err(drawing_error)?;
        root.present().map_err(drawing_error)?;
    }
    Ok(svg)
}

/// Reads chi2 per iteration from an `optimize --stats` file: `per_iteration` entries with
/// `iteration` and `chi2` (and optionally `accepted`), preceded by `initial_chi2` at
/// iteration 0 when present.
pub fn read_stats(path: &Path) -> Result<Vec<(u64, f64, bool)>, Failure> {
    let name = path.display();
    let text = std::fs::read_to_string(path).map_err(|e| (EXIT_INPUT, format!("{name}: {e}")))?;
    let json: serde_json::Value = serde_json::from_str(&text).map_err(|e| {
        let msg = e.to_string();
        // serde_json appends " at line L column C"; say it as a compiler would.
        let msg = msg.split(" at line ").next().unwrap_or(&msg).to_string();
        (
            EXIT_INPUT,
            format!("{name}:{}:{}: {msg}", e.line(), e.column().max(1)),
        )
    })?;
    let bad = |what: &str| {
        (
            EXIT_INPUT,
            format!(
                "{name}: expected {what} (a stats file written by `graphopt optimize --stats`)"
            ),
        )
    };
    let list = json
        .get("per_iteration")
        .and_then(|v| v.as_array())
        .ok_or_else(|| bad("a field `per_iteration` holding an array"))?;
    let mut points = Vec::with_capacity(list.len() + 1);
    if let Some(c) = json.get("initial_chi2").and_then(|v| v.as_f64()) {
        points.push((0, c, true));
    }
    for (k, it) in list.iter().enumerate() {
        let iteration = it
            .get("iteration")
            .and_then(|v| v.as_u64())
            .ok_or_else(|| bad(&format!("`per_iteration[{k}].iteration`, an integer")))?;
        let chi2 = it
            .get("chi2")
            .and_then(|v| v.as_f64())
            .ok_or_else(|| bad(&format!("`per_iteration[{k}].chi2`, a number")))?;
        let accepted = it.get("accepted").and_then(|v| v.as_bool()).unwrap_or(true);
        points.push((iteration, chi2, accepted));
    }
    if points.is_empty() {
        return Err(bad("at least one iteration in `per_iteration`"));
    }
    Ok(points)
}

/// Writes the map of `main` (over `before`, if given) to `path` as SVG, atomically.
pub fn write_map(
    path: &Path,
    main: &MapView,
    before: Option<&MapView>,
    name: &str,
) -> Result<(), Failure> {
    // The file name, not its folder (a temporary folder would otherwise show in the title).
    let name = Path::new(name)
        .file_name()
        .map_or_else(|| name.to_string(), |n| n.to_string_lossy().into_owned());
    let title = match before {
        Some(_) => format!(
            "{name}: initial estimate and optimized ({})",
            main.describe()
        ),
        None => format!("{name} ({})", main.describe()),
    };
    let svg = render_map(main, before, &title)?;
    write_atomic(path, svg.as_bytes()).map_err(|e| (EXIT_OUTPUT, e.to_string()))
}

fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string())
}

/// Runs `graphopt plot`.
pub fn run(args: Args) -> Result<(), Failure> {
    if let Some(stats) = &args.stats {
        let points = read_stats(stats)?;
        let title = format!("{}: chi2 per iteration", file_name(stats));
        let svg = render_chi2(&points, &title)?;
        write_atomic(&args.output, svg.as_bytes()).map_err(|e| (EXIT_OUTPUT, e.to_string()))?;
        eprintln!("wrote {}", args.output.display());
        return Ok(());
    }
    let Some(input) = &args.input else {
        return Err((
            super::EXIT_USAGE,
            "give a graph file or --stats FILE".into(),
        ));
    };
    let g = super::progress::read_graph(input)?;
    let first = MapView::new(&g, args.projection);
    drop(g);
    let (main, before) = match &args.after {
        Some(after) => {
            let g = super::progress::read_graph(after)?;
            (MapView::new(&g, args.projection), Some(first))
        }
        None => (first, None),
    };
    if !main.three_d && args.projection != Projection::Xy {
        eprintln!("note: --projection applies to 3D graphs; this 2D graph is drawn as it is");
    }
    let name = match &args.after {
        Some(after) => format!("{} -> {}", file_name(input), file_name(after)),
        None => file_name(input),
    };
    write_map(&args.output, &main, before.as_ref(), &name)?;
    eprintln!("wrote {}", args.output.display());
    Ok(())
}
