//! The g2o reader and writer: round trips, sparse ids, FIX, comments, unknown tags, and a
//! clear line-numbered error for every kind of malformed line.

use graphopt_types::io::write_atomic;
use graphopt_types::sim::world2d::{World2d, World2dConfig};
use graphopt_types::{EdgeSE2, EdgeSE2PointXY, G2oGraph, Tags, VertexPointXY, VertexSE2};

const SMALL: &str = "\
# a comment line
VERTEX_SE2 100 0 0 0
VERTEX_SE2 105 1.5 0.25 0.1   # trailing comment
VERTEX_XY 7 2 3
FIX 100
EDGE_SE2 100 105 1.5 0.25 0.1 100 0 0 100 0 1000
EDGE_SE2_XY 105 7 0.5 2.75 10 1 20
EDGE_PRIOR_SE2 105 1.5 0.25 0.1 1 0 0 1 0 1
ROBOTLASER1 1 2 3
ROBOTLASER1 4 5 6
";

#[test]
fn reads_sparse_ids_fix_comments_and_counts_unknown_tags() {
    let g = G2oGraph::parse(SMALL).unwrap();
    assert_eq!(g.graph.num_vertices(), 3);
    assert_eq!(g.graph.num_edges(), 3);
    assert_eq!(g.skipped.get("ROBOTLASER1"), Some(&2));
    let a = g.id::<VertexSE2>(100).unwrap();
    let b = g.id::<VertexSE2>(105).unwrap();
    assert!(g.graph.is_fixed(a));
    assert!(!g.graph.is_fixed(b));
    assert_eq!(g.graph.vertex(b).0.t.x, 1.5);
    assert!(g.id::<VertexPointXY>(7).is_some());
    assert!(g.id::<VertexSE2>(7).is_none(), "7 is a point, not a pose");
    let e = &g.graph.edges_of::<EdgeSE2, 3, 6>()[0];
    assert_eq!(e.information[(2, 2)], 1000.0);
    let l = &g.graph.edges_of::<EdgeSE2PointXY, 2, 5>()[0];
    assert_eq!(l.information[(0, 1)], 1.0);
    assert_eq!(l.information[(1, 0)], 1.0);
}

fn assert_same(a: &G2oGraph, b: &G2oGraph) {
    assert_eq!(a.file_ids, b.file_ids);
    assert_eq!(
        a.graph.vertices_of::<VertexSE2>(),
        b.graph.vertices_of::<VertexSE2>()
    );
    assert_eq!(
        a.graph.vertices_of::<VertexPointXY>(),
        b.graph.vertices_of::<VertexPointXY>()
    );
    assert_eq!(
        a.graph.edges_of::<EdgeSE2, 3, 6>(),
        b.graph.edges_of::<EdgeSE2, 3, 6>()
    );
    assert_eq!(
        a.graph.edges_of::<EdgeSE2PointXY, 2, 5>(),
        b.graph.edges_of::<EdgeSE2PointXY, 2, 5>()
    );
    for v in 0..a.graph.num_vertices() {
        let id = a.graph.any_vertex(v).unwrap();
        assert_eq!(a.graph.is_fixed(id), b.graph.is_fixed(id));
    }
    assert_eq!(a.graph.chi2(), b.graph.chi2());
}

#[test]
fn round_trip_is_exact() {
    let g = G2oGraph::parse(SMALL).unwrap();
    let (text, unwritten) = g.to_text(&Tags::standard());
    assert_eq!(unwritten, 0);
    let back = G2oGraph::parse(&text).unwrap();
    assert_same(&g, &back);
    // And a second round trip gives the same text.
    assert_eq!(back.to_text(&Tags::standard()).0, text);
}

#[test]
fn fix_lines_are_written_after_the_edges() {
    // GTSAM's readG2o stops reading edges at the first line it does not know: a FIX line between
    // the vertices and the edges left it none of them. g2o reads FIX anywhere.
    let g = G2oGraph::parse(SMALL).unwrap();
    let (text, _) = g.to_text(&Tags::standard());
    let lines: Vec<&str> = text.lines().collect();
    let fix = lines.iter().position(|l| l.starts_with("FIX")).unwrap();
    let last_edge = lines.iter().rposition(|l| l.starts_with("EDGE")).unwrap();
    assert!(fix > last_edge, "{text}");
    assert_eq!(lines[fix], "FIX 100");
    let back = G2oGraph::parse(&text).unwrap();
    assert!(back.graph.is_fixed(back.id::<VertexSE2>(100).unwrap()));
}

#[test]
fn round_trip_of_a_simulated_world_with_awkward_floats() {
    let mut w = World2d::simulate(
        &World2dConfig {
            poses: 500,
            ..Default::default()
        },
        17,
    );
    // Values with no short decimal form must survive too.
    let first = w.graph.id::<VertexSE2>(1).unwrap();
    w.graph.graph.vertex_mut(first).0.t.x = 0.1 + 0.2;
    w.graph.graph.vertex_mut(first).0.t.y = 1e-300;
    let (text, _) = w.graph.to_text(&Tags::standard());
    let back = G2oGraph::parse(&text).unwrap();
    assert_same(&w.graph, &back);
}

#[test]
fn write_file_and_read_back() {
    let dir = std::env::temp_dir().join(format!("graphopt-io-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("g.g2o");
    let g = G2oGraph::parse(SMALL).unwrap();
    g.write(&path).unwrap();
    let back = G2oGraph::read(&path).unwrap();
    assert_same(&g, &back);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn failed_write_leaves_the_existing_file_intact() {
    let dir = std::env::temp_dir().join(format!("graphopt-atomic-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("keep.g2o");
    std::fs::write(&path, "precious").unwrap();
    // A directory where the temporary file would go: the write must fail and not touch `path`.
    let blocker = dir.join(format!(".keep.g2o.tmp{}", std::process::id()));
    std::fs::create_dir_all(&blocker).unwrap();
    assert!(write_atomic(&path, b"new contents").is_err());
    assert_eq!(std::fs::read_to_string(&path).unwrap(), "precious");
    // Writing into a folder that does not exist fails cleanly too.
    assert!(write_atomic(&dir.join("missing/out.g2o"), b"x").is_err());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Each malformed input, the line of the error, and a fragment the message must contain.
const MALFORMED: &[(&str, usize, &str)] = &[
    ("VERTEX_SE2 0 0 0\n", 1, "end of the line"),
    ("VERTEX_SE2 0 0 0 0 7\n", 1, "`7`"),
    ("VERTEX_SE2 0 0 zero 0\n", 1, "`zero`"),
    ("VERTEX_SE2 0 0 nan 0\n", 1, "finite"),
    ("VERTEX_SE2 0 0 inf 0\n", 1, "finite"),
    ("VERTEX_SE2 x 0 0 0\n", 1, "`x`"),
    (
        "VERTEX_SE2 0 0 0 0\nVERTEX_SE2 0 1 0 0\n",
        2,
        "already defined",
    ),
    (
        "VERTEX_SE2 0 0 0 0\nEDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\n",
        2,
        "not defined",
    ),
    (
        "VERTEX_SE2 0 0 0 0\nEDGE_SE2 0 0 1 0 0 1 0 0 1 0 1\n",
        2,
        "itself",
    ),
    (
        "VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 0 0 0\nEDGE_SE2 0 1 1 0 0 1 0 0 1 0\n",
        3,
        "end of the line",
    ),
    (
        "VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 0 0 0\nEDGE_SE2 0 1 1 0 0 1 0 0 -1 0 1\n",
        3,
        "positive semi-definite",
    ),
    (
        "VERTEX_SE2 0 0 0 0\nVERTEX_XY 1 0 0\nEDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\n",
        3,
        "VertexSE2",
    ),
    ("VERTEX_SE2 0 0 0 0\nFIX 3\n", 2, "not defined"),
    ("VERTEX_SE2 0 0 0 0\nFIX\n", 2, "FIX"),
    ("VERTEX_SE2 0 0 0 0\n\u{0}\u{1}\u{2}binary\n", 2, "binary"),
];

#[test]
fn malformed_lines_give_line_numbered_errors() {
    for &(text, line, fragment) in MALFORMED {
        let err = match G2oGraph::parse(text) {
            Ok(_) => panic!("accepted malformed input {text:?}"),
            Err(e) => e,
        };
        assert_eq!(err.line, line, "{text:?}: {err}");
        let msg = err.to_string();
        assert!(
            msg.contains(fragment),
            "{text:?}: message {msg:?} lacks {fragment:?}"
        );
        assert!(msg.starts_with(&format!("line {line}")), "{msg}");
    }
    let bytes = b"VERTEX_SE2 0 0 0 0\n\xff\xfe\n";
    let err = G2oGraph::parse_bytes(bytes, &Tags::standard())
        .err()
        .expect("not UTF-8");
    assert_eq!(err.line, 2);
}

#[test]
fn read_error_names_the_file() {
    let dir = std::env::temp_dir().join(format!("graphopt-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.g2o");
    std::fs::write(
        &path,
        "VERTEX_SE2 0 0 0 0\nEDGE_SE2 0 9 1 0 0 1 0 0 1 0 1\n",
    )
    .unwrap();
    let msg = G2oGraph::read(&path).err().unwrap().to_string();
    // file:line:column: message, as a compiler prints it; column 12 is the `9`.
    assert!(
        msg.contains("bad.g2o:2:12: expected the id of a defined vertex"),
        "{msg}"
    );
    assert!(msg.contains("found `9`"), "{msg}");
    assert!(G2oGraph::read(&dir.join("missing.g2o")).is_err());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn empty_file_is_an_empty_graph() {
    let g = G2oGraph::parse("").unwrap();
    assert_eq!(g.graph.num_vertices(), 0);
}
