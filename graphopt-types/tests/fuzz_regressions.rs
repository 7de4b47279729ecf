//! Regression tests for the properties the fuzz targets check (`fuzz/`, see the README): any
//! bytes read to a graph or to an error naming the line, never a panic, and whatever reads must
//! write to text that reads back to the same thing. Each test is an input that once broke them.

use graphopt_types::io::g2o::{G2oGraph, Tags};
use graphopt_types::BalProblem;

/// What the `g2o_parse` target checks: parse, write, parse again, write again.
fn g2o_round_trip(text: &str) -> Result<(), String> {
    let tags = Tags::standard();
    let g = G2oGraph::parse_bytes(text.as_bytes(), &tags).map_err(|e| e.to_string())?;
    let (written, unwritten) = g.to_text(&tags);
    assert_eq!(unwritten, 0);
    let back = G2oGraph::parse_bytes(written.as_bytes(), &tags)
        .unwrap_or_else(|e| panic!("the writer's output does not read back: {e}\n{written}"));
    assert_eq!(back.file_ids, g.file_ids);
    assert_eq!(back.graph.num_edges(), g.graph.num_edges());
    Ok(())
}

/// What the `bal_parse` target checks.
fn bal_round_trip(text: &str) -> Result<(), String> {
    let p = BalProblem::parse(text).map_err(|e| e.to_string())?;
    let written = p.to_text().unwrap();
    let back = BalProblem::parse(&written)
        .unwrap_or_else(|e| panic!("the writer's output does not read back: {e}\n{written}"));
    assert_eq!(back.observations(), p.observations());
    assert_eq!(back.to_text().unwrap(), written);
    Ok(())
}

#[test]
fn expmap_pose_whose_inverse_overflows_is_an_error() {
    // Finite in the file, but the inverse (the estimate of a `VERTEX_SE3:EXPMAP`, the
    // measurement of an `EDGE_SE3:EXPMAP`) overflows: it used to read as a NaN estimate, which
    // the writer wrote as `NaN` and the reader then rejected.
    let q = "0 0 0.38268343236508984 0.9238795325112867";
    let vertex = format!("VERTEX_SE3:EXPMAP 0 1.7e308 1.7e308 0 {q}\n");
    let err = g2o_round_trip(&vertex).unwrap_err();
    assert!(
        err.starts_with("line 1: expected a pose whose inverse is finite (camera-to-world pose: "),
        "{err}"
    );
    let info = "1 0 0 0 0 0 1 0 0 0 0 1 0 0 0 1 0 0 1 0 1";
    let edge = format!(
        "VERTEX_SE3:EXPMAP 0 0 0 0 0 0 0 1\nVERTEX_SE3:EXPMAP 1 0 0 0 0 0 0 1\n\
         EDGE_SE3:EXPMAP 0 1 1.7e308 1.7e308 0 {q} {info}\n"
    );
    let err = g2o_round_trip(&edge).unwrap_err();
    assert!(
        err.starts_with("line 3: expected a pose whose inverse is finite (inverse measurement: "),
        "{err}"
    );
    // Large but invertible poses still read and round-trip.
    g2o_round_trip(&format!("VERTEX_SE3:EXPMAP 0 1e307 1e307 0 {q}\n")).unwrap();
}

#[test]
fn extreme_magnitudes_round_trip() {
    g2o_round_trip(
        "VERTEX_SE2 2 1e308 -1e308 1e300\n\
         VERTEX_XY 3 -1.7976931348623157e308 2.2250738585072014e-308\n\
         EDGE_SE2_XY 2 3 1e-308 5e-324 1e308 0 1e-300\n\
         VERTEX_SE3:QUAT 4 1.7e308 -1.7e308 1.7e308 0 0 0.38268343236508984 0.9238795325112867\n",
    )
    .unwrap();
    // A camera whose rotation vector's norm overflows: stored and written as read.
    bal_round_trip(
        "1 1 1\n0 0 1e308 -1e308\n1e200 1e200 1e200 1e308 -1e308 1e308 1e308 1e308 -1e308\n\
         1e308 1e308 1e308\n",
    )
    .unwrap();
}
