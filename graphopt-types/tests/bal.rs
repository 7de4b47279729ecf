//! BAL files: reading, writing (round trip bit for bit), malformed input with positions, the
//! format detector, the simulator, and the initial chi2 of the Ladybug problem
//! `problem-49-7776-pre.txt` against `bench/py/chi2_ref.py`.
//!
//! The dataset is read from `$GRAPHOPT_DATASETS` (default `../shared/datasets` relative to the
//! workspace root); when absent the test prints a skip message.

use std::path::{Path, PathBuf};
use std::process::Command;

use graphopt_core::{numeric_jacobian, Edge, Optimizer, Options};
use graphopt_types::io::bal::BalObservation;
use graphopt_types::sim::ba::{simulate, BaConfig};
use graphopt_types::{looks_like_bal, BalProblem, EdgeBalProjection, VertexBalCamera};
use nalgebra::{Vector2, Vector3};

const LADYBUG: &str = "problem-49-7776-pre.txt";
/// `initial.bal` of `python3 bench/py/chi2_ref.py problem-49-7776-pre.txt`.
const LADYBUG_CHI2: f64 = 1701824.92136168;
/// `initial.bal_front` of the same.
const LADYBUG_CHI2_FRONT: f64 = 1701604.1806823616;
/// `initial.bal_behind` of the same.
const LADYBUG_BEHIND: usize = 31;

/// `usize::MAX` on 64-bit targets.
const MAX_TOKEN: &str = "18446744073709551615";

const SMALL: &str = "2 3 4
0 0 -1.5 2.25
1 0 3e1 -4
1 1 0.5 0.5
0 2 1 -1
0.01
-0.02
0.03
0.1
0.2
-5
500
-1e-2
3e-4
0 0 0   1 2 -6
400 0 0
1
2
3
-1 0.5 4
0 0 1
";

fn relative(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
}

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the crate is in a workspace")
        .to_path_buf()
}

fn datasets() -> PathBuf {
    match std::env::var_os("GRAPHOPT_DATASETS") {
        Some(p) => PathBuf::from(p),
        None => workspace_root().join("../shared/datasets"),
    }
}

/// `initial.FIELD` (`bal`, `bal_front`, `bal_behind`) printed by the reference script.
fn live_reference(file: &Path, field: &str) -> Option<f64> {
    let script = workspace_root().join("../shared/bench/py/chi2_ref.py");
    if !script.exists() {
        return None;
    }
    let out = Command::new("python3")
        .arg(&script)
        .arg(file)
        .output()
        .ok()?;
    if !out.status.success() {
        return None;
    }
    let text = String::from_utf8(out.stdout).ok()?;
    let part = &text[text.find("\"initial\"")?..];
    let key = format!("\"{field}\":");
    let rest = &part[part.find(&key)? + key.len()..];
    let end = rest.find([',', '}'])?;
    rest[..end].trim().parse().ok()
}

fn assert_same(a: &BalProblem, b: &BalProblem) {
    assert_eq!(a.cameras.len(), b.cameras.len());
    assert_eq!(a.points.len(), b.points.len());
    assert_eq!(a.observations().unwrap(), b.observations().unwrap());
    for i in 0..a.cameras.len() {
        assert_eq!(a.camera(i).params(), b.camera(i).params(), "camera {i}");
    }
    for j in 0..a.points.len() {
        assert_eq!(a.point(j), b.point(j), "point {j}");
    }
}

#[test]
fn reads_a_small_problem() {
    let p = BalProblem::parse(SMALL).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        (p.cameras.len(), p.points.len(), p.num_observations()),
        (2, 3, 4)
    );
    assert_eq!(
        p.camera(0).params(),
        [0.01, -0.02, 0.03, 0.1, 0.2, -5.0, 500.0, -1e-2, 3e-4]
    );
    assert_eq!(
        p.camera(1).params(),
        [0.0, 0.0, 0.0, 1.0, 2.0, -6.0, 400.0, 0.0, 0.0]
    );
    assert_eq!(p.point(1), Vector3::new(-1.0, 0.5, 4.0));
    assert_eq!(
        p.observations().unwrap()[1],
        BalObservation {
            camera: 1,
            point: 0,
            uv: Vector2::new(30.0, -4.0)
        }
    );
    for j in 0..3 {
        assert!(p.graph.is_marginalized(p.points[j]));
    }
    for i in 0..2 {
        assert!(!p.graph.is_marginalized(p.cameras[i]));
    }
    // chi2 = Σ ‖π − z‖², computed by hand for the second observation.
    let (x, z) = (Vector3::new(1.0, 2.0, 3.0), Vector2::new(30.0, -4.0));
    let pc = x + Vector3::new(1.0, 2.0, -6.0);
    let pred = Vector2::new(-pc.x / pc.z, -pc.y / pc.z) * 400.0;
    let edges = p.graph.edges_of::<EdgeBalProjection, 2, 12>();
    let mut sum = 0.0;
    for (k, e) in edges.iter().enumerate() {
        let c = p.graph.vertex(e.ids.0);
        let r = c.project(&p.graph.vertex(e.ids.1).0) - e.measurement;
        if k == 1 {
            assert!((r - (pred - z)).amax() < 1e-12);
        }
        sum += r.norm_squared();
    }
    assert!(relative(p.chi2(), sum) < 1e-14);
    assert!(relative(p.graph.chi2(), sum) < 1e-12);
}

#[test]
fn round_trips_bit_for_bit() {
    let p = BalProblem::parse(SMALL).unwrap();
    let text = p.to_text().unwrap();
    let q = BalProblem::parse(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_same(&p, &q);
    assert_eq!(q.to_text().unwrap(), text);

    // Awkward values, and a file on disk written atomically.
    let mut r = BalProblem::new();
    r.add_camera(VertexBalCamera::new(
        Vector3::new(0.1 + 0.2, -1e-300, 2.5e-8),
        Vector3::new(1.0 / 3.0, -2.0 / 7.0, 1e22),
        std::f64::consts::PI * 100.0,
        -1.0 / 9.0,
        5e-324,
    ));
    r.add_camera(VertexBalCamera::default());
    r.add_point(Vector3::new(f64::MAX, f64::MIN_POSITIVE, -0.0));
    r.add_point(Vector3::new(1.0, 2.0, 3.0));
    r.add_observation(1, 1, Vector2::new(-0.1, 1e-17));
    r.add_observation(0, 1, Vector2::new(123.456, -7.0));
    let dir = std::env::temp_dir().join(format!("graphopt-bal-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("out.bal");
    r.write(&path).unwrap();
    let s = BalProblem::read(&path).unwrap_or_else(|e| panic!("{e}"));
    assert_same(&r, &s);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn rejects_malformed_files_with_positions() {
    let cases: Vec<(String, usize, usize, &str, &str)> = vec![
        // Absurd counts: rejected at the header before any allocation.
        (
            "1000000000 1000000000 1000000000\n0 0 1 1\n".into(),
            1,
            1,
            "1000000000",
            "fit the file",
        ),
        (
            format!("{MAX_TOKEN} 1 1\n"),
            1,
            1,
            MAX_TOKEN,
            "more than 2^64",
        ),
        ("2 -1 3\n".into(), 1, 3, "-1", "number of points"),
        ("x\n".into(), 1, 1, "x", "number of cameras"),
        // Index out of range.
        (
            SMALL.replacen("1 1 0.5", "2 1 0.5", 1),
            4,
            1,
            "2",
            "below 2",
        ),
        (
            SMALL.replacen("0 2 1 -1", "0 3 1 -1", 1),
            5,
            3,
            "3",
            "below 3",
        ),
        // Not finite, not a number.
        (SMALL.replacen("3e1", "inf", 1), 3, 5, "inf", "finite"),
        (
            SMALL.replacen("-0.02", "NaN", 1),
            7,
            1,
            "NaN",
            "r2 of camera 0",
        ),
        (
            SMALL.replacen("400", "4OO", 1),
            16,
            1,
            "4OO",
            "f of camera 1",
        ),
        (
            SMALL.replacen("-1 0.5 4", "-1 0.5 nan", 1),
            20,
            8,
            "nan",
            "Z of point 1",
        ),
        // Truncated.
        // (SMALL ends with a newline: the file ends on the empty line 21.)
        (SMALL.replacen("0 0 1\n", "", 1), 21, 0, "", "X of point 2"),
        (SMALL.replacen("0 0 1\n", "", 1), 21, 0, "", "truncated"),
        (
            "1 1 1\n0 0 1.5 2.5\n0.1 0.2 0.3 1 2 3 500 0.01 0.02\n1.25 2.5".into(),
            4,
            0,
            "",
            "Z of point 0",
        ),
        // Too short for its counts.
        ("1 0 1\n0".into(), 1, 1, "1", "need 16 values"),
        // Trailing tokens.
        (format!("{SMALL}7\n"), 22, 1, "7", "end of the file"),
    ];
    for (text, line, column, token, what) in cases {
        let err = match BalProblem::parse(&text) {
            Err(e) => e,
            Ok(_) => panic!("accepted:\n{text}"),
        };
        assert_eq!(
            (err.line, err.column, err.token.as_str()),
            (line, column, token),
            "{err}"
        );
        assert!(err.expected.contains(what), "{err} (wanted `{what}`)");
    }
    // Binary input.
    let err = BalProblem::parse_bytes(b"1 1 1\n\xff\xfe\n").err().unwrap();
    assert_eq!(err.line, 2);
    assert!(err.expected.contains("binary"), "{err}");
    // A NUL byte, in a token or before an error elsewhere, is reported as binary on its line.
    for (text, line) in [
        (&b"1 1 1\n0 0 1.5\x002.5\n"[..], 2),
        (b"x 1 1\n\n\x00\n", 3),
        (b"1 1 1\n0 0 1.5 2.5\n1 2 3 4 5 6 7 8 9\n1 2 3\n\x00", 5),
    ] {
        let err = BalProblem::parse_bytes(text).err().unwrap();
        assert_eq!((err.line, err.column), (line, 0), "{err}");
        assert!(err.expected.contains("NUL"), "{err}");
    }
    // A missing file names the path.
    let err = BalProblem::read(Path::new("/nonexistent/graphopt.bal"))
        .err()
        .unwrap();
    assert!(err.to_string().contains("/nonexistent/graphopt.bal"));
    let bad = std::env::temp_dir().join(format!("graphopt-bal-bad-{}", std::process::id()));
    std::fs::write(&bad, SMALL.replacen("1 1 0.5", "1 9 0.5", 1)).unwrap();
    let err = BalProblem::read(&bad).err().unwrap();
    let _ = std::fs::remove_file(&bad);
    assert!(
        err.to_string().contains(":4:3: expected point index"),
        "{err}"
    );
}

#[test]
fn detects_the_format() {
    assert!(looks_like_bal(SMALL.as_bytes()));
    assert!(looks_like_bal(b"\n\n  49 7776 31843\n0 0 1 2\n"));
    assert!(looks_like_bal(b"# comment\n0 0 0\n"));
    assert!(!looks_like_bal(b"VERTEX_SE2 0 0 0 0\n"));
    assert!(!looks_like_bal(b"1 2\n"));
    assert!(!looks_like_bal(b"1 2 3 4\n"));
    assert!(!looks_like_bal(b"1 -2 3\n"));
    assert!(!looks_like_bal(b"1 2.0 3\n"));
    assert!(!looks_like_bal(b""));
    assert!(!looks_like_bal(b"\xff\xff\n"));
}

#[test]
fn ladybug_initial_chi2_matches_the_reference() {
    let path = datasets().join(LADYBUG);
    if !path.exists() {
        eprintln!(
            "SKIPPED: {} not found (set GRAPHOPT_DATASETS to the datasets folder)",
            path.display()
        );
        return;
    }
    let bytes = std::fs::read(&path).unwrap();
    assert!(looks_like_bal(&bytes));
    let t = std::time::Instant::now();
    let p = BalProblem::read(&path).unwrap_or_else(|e| panic!("{e}"));
    let read_s = t.elapsed().as_secs_f64();
    assert_eq!(
        (p.cameras.len(), p.points.len(), p.num_observations()),
        (49, 7776, 31843)
    );
    let (chi2, front, behind) = (p.chi2(), p.chi2_front(), p.num_behind());
    eprintln!(
        "{LADYBUG}: read in {read_s:.3} s; chi2 {chi2:.12e} (reference {LADYBUG_CHI2:.12e}, \
         relative {:.1e}), front {front:.12e} (relative {:.1e}), behind {behind}",
        relative(chi2, LADYBUG_CHI2),
        relative(front, LADYBUG_CHI2_FRONT)
    );
    assert!(relative(chi2, LADYBUG_CHI2) < 1e-9);
    assert!(relative(p.graph.chi2(), LADYBUG_CHI2) < 1e-9);
    assert!(relative(front, LADYBUG_CHI2_FRONT) < 1e-9);
    assert_eq!(behind, LADYBUG_BEHIND);
    match (
        live_reference(&path, "bal"),
        live_reference(&path, "bal_front"),
    ) {
        (Some(live), Some(live_front)) => {
            eprintln!(
                "{LADYBUG}: chi2_ref.py reports bal {live:.12e} (relative {:.1e}), bal_front \
                 {live_front:.12e} (relative {:.1e})",
                relative(chi2, live),
                relative(front, live_front)
            );
            assert!(relative(chi2, live) < 1e-9);
            assert!(relative(front, live_front) < 1e-9);
        }
        _ => eprintln!("{LADYBUG}: chi2_ref.py not run (python3 or the script unavailable)"),
    }
    // Cost of the analytic Jacobian over every observation (printed, not asserted), and its
    // agreement with central differences on the real data.
    let edges = p.graph.edges_of::<EdgeBalProjection, 2, 12>();
    let refs = |e: &EdgeBalProjection| (p.graph.vertex(e.ids.0), p.graph.vertex(e.ids.1));
    let fetched: Vec<_> = edges.iter().map(|e| (e, refs(e))).collect();
    let t = std::time::Instant::now();
    let mut acc = 0.0;
    for _ in 0..10 {
        for &(e, x) in &fetched {
            let (r, j) = e.linearize(x);
            acc += r[0] + j[(1, 11)];
        }
    }
    let per_edge = t.elapsed().as_secs_f64() / (10 * edges.len()) as f64;
    let mut worst = 0.0f64;
    for e in edges.iter().step_by(97) {
        let (_, j) = e.linearize(refs(e));
        let num = numeric_jacobian(e, refs(e));
        worst = worst.max((j - num).amax() / num.amax());
    }
    eprintln!(
        "{LADYBUG}: linearize {:.0} ns per observation (checksum {acc:.3e}); analytic vs \
         numeric on {} observations: max relative deviation {worst:.1e}",
        per_edge * 1e9,
        edges.len().div_ceil(97)
    );
    assert!(worst < 1e-6);
    // Writing and reading back reproduces the problem exactly.
    let text = p.to_text().unwrap();
    let q = BalProblem::parse(&text).unwrap();
    assert_same(&p, &q);
    assert_eq!(q.chi2(), chi2);
}

#[test]
fn simulated_world_is_consistent_and_optimizable() {
    let config = BaConfig {
        num_cameras: 8,
        num_points: 150,
        ..Default::default()
    };
    let w = simulate(&config, 42);
    let again = simulate(&config, 42);
    assert_same(&w.problem, &again.problem);
    let p = &w.problem;
    let no = p.num_observations();
    assert_eq!(p.cameras.len(), 8);
    assert_eq!(p.points.len(), w.true_points.len());
    assert!(
        p.points.len() > 100 && no >= 2 * p.points.len(),
        "{no} observations"
    );
    assert_eq!(p.num_behind(), 0);
    for j in 0..p.points.len() {
        assert!(p.graph.is_marginalized(p.points[j]));
    }
    // The truth scores chi2 ≈ 2·no·σ² (a χ² variable with 2·no degrees of freedom).
    let truth = w.ground_truth();
    let (chi2_truth, dof) = (truth.chi2(), 2.0 * no as f64);
    assert!(
        (chi2_truth - dof).abs() < 6.0 * (2.0 * dof).sqrt(),
        "ground-truth chi2 {chi2_truth} for {dof} degrees of freedom"
    );
    let chi2_initial = p.chi2();
    assert!(
        chi2_initial > 10.0 * chi2_truth,
        "{chi2_initial} vs {chi2_truth}"
    );
    // The true cameras look at the origin from the circle.
    for c in &w.true_cameras {
        let centre = c.center();
        assert!((centre.xy().norm() - config.camera_radius).abs() < 1e-9);
        assert!(c.to_camera(&Vector3::zeros()).z < 0.0);
    }

    let mut g = w.problem;
    let summary = Optimizer::new(Options {
        max_iterations: 30,
        ..Default::default()
    })
    .optimize(&mut g.graph)
    .unwrap_or_else(|e| panic!("{e}"));
    eprintln!(
        "simulated BA: {} cameras, {} points, {no} observations; chi2 truth {chi2_truth:.3e}, \
         initial {:.3e}, LM final {:.3e} after {} iterations ({})",
        g.cameras.len(),
        g.points.len(),
        summary.initial_chi2,
        summary.final_chi2,
        summary.iterations,
        summary.stop_reason
    );
    // Reaches the noise floor: the optimum fits part of the noise, leaving a χ² with
    // 2·no − (9·cameras + 3·points − 7) degrees of freedom (7: the similarity gauge).
    let free = 9 * g.cameras.len() + 3 * g.points.len() - 7;
    let dof_final = (2 * no - free) as f64;
    assert!(
        (summary.final_chi2 - dof_final).abs() < 6.0 * (2.0 * dof_final).sqrt(),
        "final chi2 {} for {dof_final} residual degrees of freedom",
        summary.final_chi2
    );
    assert!(summary.final_chi2 < chi2_truth);
}

/// The initial estimate's error is the same everywhere along a street: the far end of a long
/// street starts a few pixels off, as the near end (and as the BAL files, Ladybug-49 about 7
/// pixels RMS), not by the rotation noise times the camera's distance from the world's origin.
#[test]
fn a_long_streets_initial_error_does_not_grow_along_it() {
    use graphopt_types::sim::ba::BaLayout;
    let config = BaConfig {
        layout: BaLayout::Street,
        num_cameras: 1000,
        num_points: 20_000,
        ..Default::default()
    };
    let w = simulate(&config, 7);
    let p = &w.problem;
    let truth = w.ground_truth();
    // Mean chi2 per observation of the initial estimate, over the first and the last tenth
    // of the street (by camera), and what the truth scores there.
    let (mut near, mut far, mut n_near, mut n_far) = (0.0, 0.0, 0usize, 0usize);
    for o in p.observations().unwrap() {
        let r = p.camera(o.camera).project(&p.point(o.point)) - o.uv;
        if o.camera < 100 {
            near += r.norm_squared();
            n_near += 1;
        } else if o.camera >= 900 {
            far += r.norm_squared();
            n_far += 1;
        }
    }
    let (near, far) = (near / n_near as f64, far / n_far as f64);
    let floor = truth.chi2() / p.num_observations() as f64;
    eprintln!("initial chi2 per observation: near {near:.1}, far {far:.1}; truth {floor:.2}");
    assert!(
        n_near > 1000 && n_far > 1000,
        "{n_near} / {n_far} observations"
    );
    // Rotation 0.01 rad at f = 500 is 5 px per axis, centre and point 0.05 at 8-24 m about 3:
    // about 100 per observation. Turning the cameras about the world's origin instead moved
    // the far tenth's centres (900 m out) by about 9 m: 235,025 per observation there.
    assert!(near > 10.0 * floor && near < 400.0, "near end {near}");
    assert!(
        far < 400.0 && far < 3.0 * near,
        "far end {far} against near end {near}"
    );
}

type Values = (Vec<(usize, usize, f64, f64)>, Vec<[f64; 9]>, Vec<[f64; 3]>);

/// The values a BAL text holds, read the plain way (ASCII-whitespace tokens, `str::parse`): the
/// reference the reader must match whatever the separators and the number formats.
fn reference_values(text: &str) -> Values {
    let mut toks = text.split_ascii_whitespace();
    let int = |toks: &mut std::str::SplitAsciiWhitespace| -> usize {
        toks.next().unwrap().parse().unwrap()
    };
    let (nc, np, no) = (int(&mut toks), int(&mut toks), int(&mut toks));
    let num = |toks: &mut std::str::SplitAsciiWhitespace| -> f64 {
        toks.next().unwrap().parse().unwrap()
    };
    let obs = (0..no)
        .map(|_| {
            let (c, p) = (int(&mut toks), int(&mut toks));
            (c, p, num(&mut toks), num(&mut toks))
        })
        .collect();
    let cameras = (0..nc)
        .map(|_| std::array::from_fn(|_| num(&mut toks)))
        .collect();
    let points = (0..np)
        .map(|_| std::array::from_fn(|_| num(&mut toks)))
        .collect();
    assert!(toks.next().is_none());
    (obs, cameras, points)
}

#[test]
fn reads_any_whitespace_and_number_format_identically() {
    // Separators of every kind (CRLF, tabs, form feeds, runs of them, none at the end), indices
    // with a sign or leading zeros or more than 19 digits, and numbers in every form `str::parse`
    // takes: signs, exponents, no integer or no fraction part, more than 19 significant digits,
    // subnormals and the extremes.
    let numbers = [
        "1",
        "-2",
        "+3.5",
        ".5",
        "-.25",
        "5.",
        "1e3",
        "1E-3",
        "-2.5e+2",
        "0",
        "-0",
        "007.50",
        "123456789012345678901234567890",
        "0.1000000000000000055511151231257827021181583404541015625",
        "3.141592653589793238462643383279",
        "4.9e-324",
        "2.2250738585072014e-308",
        "1.7976931348623157e308",
        "-1e-320",
        "0.000001",
        "1234567.125",
        "9007199254740993",
        "223.54131742500854",
        "-76.38247313230437",
        "1e22",
        "1e23",
        "0e0",
        "+0.0e-0",
    ];
    let separators = [
        " ", "\n", "\r\n", "\t", "  ", " \t ", "\x0c", "\n\n", " \r\n\t",
    ];
    let mut state = 0x2545_f491_4f6c_dd1d_u64;
    let mut next = move |n: usize| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state % n as u64) as usize
    };
    for trial in 0..200 {
        let (nc, np, no) = (1 + next(3), 1 + next(4), next(6));
        let mut text = String::new();
        let sep = |text: &mut String, next: &mut dyn FnMut(usize) -> usize| {
            text.push_str(separators[next(separators.len())]);
        };
        if trial % 3 == 0 {
            sep(&mut text, &mut next);
        }
        let index = |i: usize, next: &mut dyn FnMut(usize) -> usize| match next(4) {
            0 => format!("+{i}"),
            1 => format!("000{i}"),
            2 => format!("{i:025}"),
            _ => i.to_string(),
        };
        for v in [nc, np, no] {
            text.push_str(&index(v, &mut next));
            sep(&mut text, &mut next);
        }
        for _ in 0..no {
            text.push_str(&index(next(nc), &mut next));
            sep(&mut text, &mut next);
            text.push_str(&index(next(np), &mut next));
            sep(&mut text, &mut next);
            for _ in 0..2 {
                text.push_str(numbers[next(numbers.len())]);
                sep(&mut text, &mut next);
            }
        }
        for _ in 0..9 * nc + 3 * np {
            text.push_str(numbers[next(numbers.len())]);
            sep(&mut text, &mut next);
        }
        if trial % 2 == 0 {
            // No separator at the end.
            text.truncate(text.trim_end().len());
        }
        let p = BalProblem::parse(&text).unwrap_or_else(|e| panic!("{e}\n{text:?}"));
        let (obs, cameras, points) = reference_values(&text);
        let got: Vec<_> = p
            .observations()
            .unwrap()
            .iter()
            .map(|o| (o.camera, o.point, o.uv.x, o.uv.y))
            .collect();
        let bits = |v: &[(usize, usize, f64, f64)]| -> Vec<(usize, usize, u64, u64)> {
            v.iter()
                .map(|&(c, q, x, y)| (c, q, x.to_bits(), y.to_bits()))
                .collect()
        };
        assert_eq!(bits(&got), bits(&obs), "{text:?}");
        for (i, c) in cameras.iter().enumerate() {
            assert_eq!(
                p.camera(i).params().map(f64::to_bits),
                c.map(f64::to_bits),
                "camera {i} of {text:?}"
            );
        }
        for (j, x) in points.iter().enumerate() {
            assert_eq!(
                <[f64; 3]>::from(p.point(j)).map(f64::to_bits),
                x.map(f64::to_bits),
                "point {j} of {text:?}"
            );
        }
    }
}

#[test]
fn positions_errors_across_any_separators() {
    let cases: Vec<(&[u8], usize, usize, &str, &str)> = vec![
        // CRLF lines and tabs: the column counts bytes from the start of the line.
        (b"1 1 1\r\n0\t0 x 2\r\n", 2, 5, "x", "x of observation 0"),
        (b"1 1 1\r\n\r\n  0 0 1 2\r\n1 2 3 4 5 6 7 8 9\r\n1 2 3 4\r\n", 5, 7, "4", "end of the file"),
        // A control character that is not whitespace (vertical tab) belongs to its token, as
        // does a non-ASCII character, wherever it falls in a long token.
        (b"1 1 1\n0 0 1.000000000\x0b5 2\n", 2, 5, "1.000000000\x0b5", "x of observation 0"),
        (b"1 1 1\n0 0 1.5 2.00000000000\xc3\xa9\n", 2, 9, "2.00000000000\u{e9}", "y of observation 0"),
        (b"1 1 1\n0 0 1.5 2.5\n1 2 3 4 5 6 7 8 9\n1\x0c2", 4, 0, "", "truncated"),
        // An index with more than 19 digits that does not fit.
        (b"1 1 1\n0 000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000001 1.5 2.5\n", 2, 3, "000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000001", "below 1"),
        (b"2 1 1\n99999999999999999999 0 1.5 2.5\n", 2, 1, "99999999999999999999", "camera index"),
    ];
    for (text, line, column, token, what) in cases {
        // Room for the counts: trailing spaces (the last line stays the last line).
        let text = [text, &[b' '; 40][..]].concat();
        let err = match BalProblem::parse_bytes(&text) {
            Err(e) => e,
            Ok(_) => panic!("accepted: {:?}", String::from_utf8_lossy(&text)),
        };
        assert_eq!(
            (err.line, err.column, err.token.as_str()),
            (line, column, token),
            "{err}"
        );
        assert!(err.expected.contains(what), "{err} (wanted `{what}`)");
    }
}
