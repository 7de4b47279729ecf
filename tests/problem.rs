//! The problem API (`graphopt::problem`) as a library user meets it: any format by content,
//! compressed or not; one gauge rule; the solver policy; and the command line giving the same
//! answer as the library, bit for bit.

#[path = "support/datasets.rs"]
mod datasets;
use datasets::dataset;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

use graphopt::problem::{Format, Gauge, Problem, ProblemError, Settings, SolverKind};

fn temp_dir(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("graphopt-problem-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn gzip(path: &Path, text: &[u8]) {
    // A stored (uncompressed) deflate stream in a gzip member: enough for the reader, with no
    // compression library needed by the test.
    let mut out = vec![0x1f, 0x8b, 8, 0, 0, 0, 0, 0, 0, 255];
    for (k, chunk) in text.chunks(65535).enumerate() {
        let last = (k + 1) * 65535 >= text.len();
        out.push(u8::from(last));
        let n = chunk.len() as u16;
        out.extend_from_slice(&n.to_le_bytes());
        out.extend_from_slice(&(!n).to_le_bytes());
        out.extend_from_slice(chunk);
    }
    out.extend_from_slice(&crc32(text).to_le_bytes());
    out.extend_from_slice(&(text.len() as u32).to_le_bytes());
    std::fs::File::create(path)
        .unwrap()
        .write_all(&out)
        .unwrap();
}

fn crc32(data: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in data {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

/// Poses listed with the larger id first: the gauge rule fixes the smallest id (g2o's), not
/// the first vertex read.
const UNSORTED: &str = "\
VERTEX_SE2 7 1 0 0
VERTEX_SE2 3 0 0 0
VERTEX_XY 1 5 5
EDGE_SE2 3 7 1 0 0 100 0 0 100 0 100
EDGE_SE2_XY 3 1 5 5 10 0 10
";

#[test]
fn the_gauge_rule_fixes_the_pose_with_the_smallest_file_id() {
    let mut p = Problem::parse(UNSORTED.as_bytes(), None, "unsorted.g2o").unwrap();
    assert_eq!(p.default_gauge(), Gauge::FixOne);
    let out = p.optimize(&Settings::default(), |_| {}).unwrap();
    // Vertex 1 is a point (dimension 2), not a candidate; 3 is the smallest pose id.
    assert_eq!(out.gauge_fixed, Some(3));
    assert!(p.graph().is_fixed(p.vertex_of(3).unwrap()));
    assert!(!p.graph().is_fixed(p.vertex_of(7).unwrap()));
    // Anchored: nothing to fix, and an unanchored graph is an error.
    let mut q = Problem::parse(UNSORTED.as_bytes(), None, "unsorted.g2o").unwrap();
    let settings = Settings {
        gauge: Some(Gauge::Anchored),
        ..Settings::default()
    };
    let err = q.optimize(&settings, |_| {}).unwrap_err();
    assert!(matches!(err, ProblemError::Optimize { .. }), "{err}");
}

#[test]
fn every_format_is_read_by_content_plain_or_gzip() {
    let dir = temp_dir("formats");
    let toro = "VERTEX2 0 0 0 0\nVERTEX2 1 1.1 0 0\nEDGE2 0 1 1 0 0 100 0 100 100 0 0\n";
    let bal = "1 2 2\n0 0 1 -1\n0 1 1 1\n0 0 0 0 0 0 500 0 0\n0 0 -5\n1 1 -5\n";
    let cases: [(&str, &str, Format); 3] = [
        ("a.graph", toro, Format::Toro),
        ("b.txt", bal, Format::Bal),
        ("c.g2o", UNSORTED, Format::G2o),
    ];
    for (name, text, format) in cases {
        let plain = dir.join(name);
        std::fs::write(&plain, text).unwrap();
        // The name says nothing: a gzip file named .g2o holding TORO is still TORO.
        let packed = dir.join(format!("{name}.data"));
        gzip(&packed, text.as_bytes());
        for path in [&plain, &packed] {
            let p = Problem::read(path).unwrap();
            assert_eq!(p.format(), format, "{}", path.display());
            assert_eq!(p.describe().format, format);
        }
    }
    // TORO through the registry: optimized, written back as TORO.
    let mut p = Problem::read(&dir.join("a.graph.data")).unwrap();
    let out = p.optimize(&Settings::default(), |_| {}).unwrap();
    assert!(out.summary.final_chi2 < 1e-12);
    p.write(&dir.join("out.graph")).unwrap();
    let back = Problem::read(&dir.join("out.graph")).unwrap();
    assert_eq!(back.format(), Format::Toro);
    assert_eq!(back.graph().chi2(), p.graph().chi2());
}

#[test]
fn bundle_adjustment_in_g2o_is_solved_by_the_schur_complement() {
    let text = "\
PARAMS_CAMERAPARAMETERS 0 500 320 240 0
VERTEX_SE3:EXPMAP 0 0 0 0 0 0 0 1
VERTEX_TRACKXYZ 1 0 0 5
EDGE_PROJECT_XYZ2UV:EXPMAP 1 0 0 320 240 1 0 1
";
    let p = Problem::parse(text.as_bytes(), None, "ba.g2o").unwrap();
    assert!(p.is_bundle_adjustment());
    assert_eq!(p.default_solver(), SolverKind::Schur);
    let p = Problem::parse(UNSORTED.as_bytes(), None, "slam.g2o").unwrap();
    assert_eq!(p.default_solver(), SolverKind::Cholesky);
}

/// The CLI is a layer over the library: the same file, the same defaults, the same bytes out.
#[test]
fn the_cli_and_the_library_write_the_same_bytes() {
    let dir = temp_dir("same");
    for name in ["input_INTEL_g2o.g2o", "simulation-pose-landmark.g2o"] {
        let Some(path) = dataset(name) else { continue };
        let cli_out = dir.join(format!("cli-{name}"));
        let status = Command::new(env!("CARGO_BIN_EXE_graphopt"))
            .args(["optimize", "-q", "-i", "30", "-o"])
            .arg(&cli_out)
            .arg(&path)
            .status()
            .unwrap();
        assert!(status.success());
        let mut p = Problem::read(&path).unwrap();
        let settings = Settings {
            max_iterations: 30,
            ..Settings::default()
        };
        p.optimize(&settings, |_| {}).unwrap();
        let lib_out = dir.join(format!("lib-{name}"));
        p.write(&lib_out).unwrap();
        assert!(
            std::fs::read(&cli_out).unwrap() == std::fs::read(&lib_out).unwrap(),
            "{name}: CLI and library outputs differ"
        );
    }
}

/// Marginals come from the system the optimization used (Cholesky or dense here), and agree
/// with a fresh double-precision factorization of the same `H`.
#[test]
fn marginals_reuse_the_optimizations_system() {
    use graphopt::types::sim::world2d::{World2d, World2dConfig};
    for solver in [SolverKind::Cholesky, SolverKind::Dense, SolverKind::Pcg] {
        let world = World2d::simulate(&World2dConfig::for_poses(200), 3);
        let mut p = Problem::from_graph(world.graph, "world");
        let settings = Settings {
            solver: Some(solver),
            ..Settings::default()
        };
        p.optimize(&settings, |_| {}).unwrap();
        let ids = [5, 100, 199];
        let got = p.marginals(&ids).unwrap();
        let vs: Vec<_> = ids.iter().map(|&i| p.vertex_of(i).unwrap()).collect();
        let want = graphopt::core::marginals::covariances(p.graph(), &vs, &[]).unwrap();
        for (g, w) in got.iter().zip(&want.blocks) {
            let err = (g - w).amax() / w.amax();
            assert!(err < 1e-9, "{solver:?}: {err:e}\n{g}\n{w}");
        }
        // Far from the fixed pose the uncertainty is larger.
        assert!(got[2].trace() > got[0].trace(), "{solver:?}");
    }
}
