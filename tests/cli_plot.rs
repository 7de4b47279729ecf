//! `graphopt plot` and `optimize --plot`, run as a user would: the built binary on a simulated
//! world in a temporary folder. Each SVG must be well-formed XML and show one dot per pose (a
//! `<circle>` filled with the trajectory colour), the trajectory as polylines through every
//! pose, and one line per loop closure.

#[path = "support/cli.rs"]
mod support_cli;
use std::path::{Path, PathBuf};
use support_cli::graphopt;

/// The colours `src/cli/plot.rs` draws with (SVG `#RRGGBB`).
const TRAJECTORY: &str = "#1F77B4";
const BEFORE: &str = "#A0A0A0";
const CLOSURE: &str = "#D62728";

fn ok(args: &[&str]) -> String {
    let out = graphopt(args);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(
        out.status.success(),
        "graphopt {args:?} failed: {stderr}{}",
        String::from_utf8_lossy(&out.stdout)
    );
    stderr
}

/// A fresh temporary folder for one test.
fn temp_dir(test: &str) -> PathBuf {
    support_cli::temp_dir("cli-plot", test)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// What a map SVG shows, counted from its elements.
#[derive(Debug, Default)]
struct Drawn {
    /// `<circle>`s filled with the trajectory colour: one per pose.
    dots: usize,
    /// Points of the trajectory-coloured polylines.
    trajectory_points: usize,
    /// Points of the grey (initial estimate) polylines.
    before_points: usize,
    /// Closure-coloured polylines (one per loop closure).
    closures: usize,
    /// All `<text>` contents.
    texts: Vec<String>,
}

fn inspect(svg_path: &Path) -> Drawn {
    let text = std::fs::read_to_string(svg_path).unwrap();
    let doc = roxmltree::Document::parse(&text).expect("well-formed SVG (XML)");
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    let mut d = Drawn::default();
    for n in doc.descendants().filter(|n| n.is_element()) {
        let points = || {
            n.attribute("points")
                .unwrap_or("")
                .split_whitespace()
                .count()
        };
        match n.tag_name().name() {
            "circle" if n.attribute("fill") == Some(TRAJECTORY) => d.dots += 1,
            "polyline" => match n.attribute("stroke") {
                Some(TRAJECTORY) => d.trajectory_points += points(),
                Some(BEFORE) => d.before_points += points(),
                Some(CLOSURE) => d.closures += 1,
                _ => {}
            },
            "text" => d.texts.push(n.text().unwrap_or("").trim().to_string()),
            _ => {}
        }
    }
    d
}

/// The number of loop closures `simulate` reports ("…, N loop closures, …").
fn closures_reported(stderr: &str) -> usize {
    let words: Vec<&str> = stderr.split_whitespace().collect();
    let k = words
        .windows(2)
        .position(|w| w[1] == "loop")
        .expect("simulate reports its loop closures");
    words[k].parse().unwrap()
}

#[test]
fn map_of_a_simulated_world() {
    let dir = temp_dir("map");
    let world = dir.join("w.g2o");
    let svg = dir.join("map.svg");
    let report = ok(&["simulate", "2d", "--poses", "300", "-o", s(&world)]);
    ok(&["plot", s(&world), "-o", s(&svg)]);
    let d = inspect(&svg);
    assert_eq!(d.dots, 300, "one dot per pose");
    assert_eq!(
        d.trajectory_points, 300,
        "the odometry chain passes through every pose"
    );
    assert_eq!(d.before_points, 0);
    assert_eq!(d.closures, closures_reported(&report));
    assert!(d.closures > 0, "the simulated world has loop closures");
    assert!(
        d.texts.iter().any(|t| t.contains("300 poses")),
        "{:?}",
        d.texts
    );
    assert!(d.texts.iter().any(|t| t == "x [m]") && d.texts.iter().any(|t| t == "y [m]"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn optimize_plots_before_and_after() {
    let dir = temp_dir("optimize");
    let world = dir.join("w.g2o");
    let out = dir.join("o.g2o");
    let svg = dir.join("map.svg");
    let svg2 = dir.join("map2.svg");
    ok(&["simulate", "2d", "--poses", "200", "-o", s(&world)]);
    ok(&[
        "optimize",
        s(&world),
        "-i",
        "10",
        "-q",
        "-o",
        s(&out),
        "--plot",
        s(&svg),
    ]);
    let d = inspect(&svg);
    assert_eq!(d.dots, 200, "one dot per optimized pose");
    assert_eq!(d.trajectory_points, 200);
    assert_eq!(d.before_points, 200, "the initial estimate is drawn too");
    assert!(d.texts.iter().any(|t| t == "initial estimate"));

    // The same picture from the two files.
    ok(&["plot", s(&world), "--after", s(&out), "-o", s(&svg2)]);
    let d2 = inspect(&svg2);
    assert_eq!(
        (d2.dots, d2.trajectory_points, d2.before_points),
        (200, 200, 200)
    );
    assert_eq!(d2.closures, d.closures);

    // Different estimates, different pictures: the initial estimate is not the optimized one.
    let a = std::fs::read_to_string(&svg).unwrap();
    let before_line = a
        .lines()
        .find(|l| l.contains(BEFORE) && l.contains("points"))
        .unwrap();
    let after_line = a
        .lines()
        .find(|l| l.contains(TRAJECTORY) && l.contains("points"))
        .unwrap();
    let pts = |l: &str| l.split("points=\"").nth(1).unwrap().to_string();
    assert_ne!(pts(before_line), pts(after_line));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_built_in_world_plots_in_one_go() {
    let dir = temp_dir("builtin");
    let svg = dir.join("map.svg");
    ok(&["optimize", "-q", "-i", "5", "--plot", s(&svg)]);
    let d = inspect(&svg);
    assert_eq!(d.dots, 1000, "the default simulated world has 1000 poses");
    assert_eq!(d.before_points, 1000);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Four 3D poses on a vertical square (x–z plane), with odometry and one loop closure.
const SQUARE_3D: &str = "\
VERTEX_SE3:QUAT 0 0 0 0 0 0 0 1
VERTEX_SE3:QUAT 1 1 0 0 0 0 0 1
VERTEX_SE3:QUAT 2 1 0 1 0 0 0 1
VERTEX_SE3:QUAT 3 0 0 1 0 0 0 1
FIX 0
EDGE_SE3:QUAT 0 1 1 0 0 0 0 0 1 1 0 0 0 0 0 1 0 0 0 0 1 0 0 0 1 0 0 1 0 1
EDGE_SE3:QUAT 1 2 0 0 1 0 0 0 1 1 0 0 0 0 0 1 0 0 0 0 1 0 0 0 1 0 0 1 0 1
EDGE_SE3:QUAT 2 3 -1 0 0 0 0 0 1 1 0 0 0 0 0 1 0 0 0 0 1 0 0 0 1 0 0 1 0 1
EDGE_SE3:QUAT 0 3 0 0 1 0 0 0 1 1 0 0 0 0 0 1 0 0 0 0 1 0 0 0 1 0 0 1 0 1
";

#[test]
fn three_d_graphs_are_projected() {
    let dir = temp_dir("3d");
    let file = dir.join("square.g2o");
    std::fs::write(&file, SQUARE_3D).unwrap();
    for (projection, y_axis) in [("xy", "y [m]"), ("xz", "z [m]"), ("yz", "z [m]")] {
        let svg = dir.join(format!("{projection}.svg"));
        ok(&["plot", s(&file), "--projection", projection, "-o", s(&svg)]);
        let d = inspect(&svg);
        assert_eq!(d.dots, 4, "{projection}");
        assert_eq!(d.trajectory_points, 4, "{projection}");
        assert_eq!(d.closures, 1, "{projection}");
        assert!(
            d.texts.iter().any(|t| t == y_axis),
            "{projection}: {:?}",
            d.texts
        );
    }
    // Top-down, x–y: the poses at z = 1 fall on those at z = 0; side view x–z: four corners.
    let distinct = |name: &str| {
        let text = std::fs::read_to_string(dir.join(name)).unwrap();
        let doc = roxmltree::Document::parse(&text).unwrap();
        let mut centres: Vec<(String, String)> = doc
            .descendants()
            .filter(|n| n.has_tag_name("circle") && n.attribute("fill") == Some(TRAJECTORY))
            .map(|n| {
                (
                    n.attribute("cx").unwrap().into(),
                    n.attribute("cy").unwrap().into(),
                )
            })
            .collect();
        centres.sort();
        centres.dedup();
        centres.len()
    };
    assert_eq!(distinct("xy.svg"), 2);
    assert_eq!(distinct("xz.svg"), 4);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn chi2_per_iteration_from_stats() {
    let dir = temp_dir("stats");
    let world = dir.join("w.g2o");
    let stats = dir.join("stats.json");
    let svg = dir.join("chi2.svg");
    ok(&["simulate", "2d", "--poses", "200", "-o", s(&world)]);
    ok(&["optimize", s(&world), "-q", "-i", "8", "--stats", s(&stats)]);
    ok(&["plot", "--stats", s(&stats), "-o", s(&svg)]);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    let iterations = json["per_iteration"].as_array().unwrap();
    let accepted = iterations
        .iter()
        .filter(|it| it["accepted"].as_bool().unwrap_or(true))
        .count();
    let d = inspect(&svg);
    // The initial chi2 at iteration 0, then one point per iteration.
    assert_eq!(d.trajectory_points, iterations.len() + 1);
    assert_eq!(d.dots, accepted + 1);
    assert!(
        d.texts.iter().any(|t| t.contains("log scale")),
        "{:?}",
        d.texts
    );

    // A stats file that is not JSON: file:line:col and exit code 3, nothing written.
    let bad = dir.join("bad.json");
    std::fs::write(&bad, "{\n  \"per_iteration\": [1,\n").unwrap();
    let svg2 = dir.join("chi2-bad.svg");
    let out = graphopt(&["plot", "--stats", s(&bad), "-o", s(&svg2)]);
    assert_eq!(out.status.code(), Some(3));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.json:3:"), "{err}");
    assert!(!svg2.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}
