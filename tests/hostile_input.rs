//! Hostile input, end to end: `graphopt optimize BAD -o OUT` on a malformed file must exit
//! non-zero with a compiler-style `file:line:col:` message naming the problem, and must not
//! create `OUT` (nor leave a temporary file beside it). The readers' own tests cover the same
//! cases at the library level; these check that nothing between the reader and the user (format
//! detection, the optimizer, the writer) panics or writes a partial result.
//!
//! "Non-symmetric information matrices" cannot be expressed in g2o: a file holds only the upper
//! triangle, row-major, and the reader mirrors it. What a user may write instead, the full
//! matrix, is rejected as extra tokens ([`full_information_matrix_is_extra_tokens`]).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Exit code for bad input.
const EXIT_INPUT: i32 = 3;
/// Exit code for a failed optimization (here: nothing to optimize).
const EXIT_OPTIMIZE: i32 = 4;

fn temp_dir(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("graphopt-hostile-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs `graphopt optimize <dir>/<name> -o <dir>/out.<ext>` on `contents` (through `sh` with
/// the virtual memory capped at `memory_kib`, when given) and checks that only the input is
/// left in the folder. Returns the output and the input's path.
fn run(test: &str, name: &str, contents: &[u8], memory_kib: Option<u64>) -> (Output, PathBuf) {
    let dir = temp_dir(test);
    let input = dir.join(name);
    std::fs::write(&input, contents).unwrap();
    let ext = Path::new(name).extension().unwrap().to_str().unwrap();
    let out_path = dir.join(format!("out.{ext}"));
    let bin = env!("CARGO_BIN_EXE_graphopt");
    let out = match memory_kib {
        None => Command::new(bin)
            .args(["optimize", "-q"])
            .arg(&input)
            .arg("-o")
            .arg(&out_path)
            .output()
            .expect("run graphopt"),
        Some(kib) => Command::new("sh")
            .arg("-c")
            .arg(format!(
                "ulimit -v {kib} && exec \"$0\" optimize -q \"$1\" -o \"$2\""
            ))
            .arg(bin)
            .arg(&input)
            .arg(&out_path)
            .output()
            .expect("run graphopt under sh"),
    };
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        left,
        [name.to_string()],
        "{test}: only the input may be left in the folder (stderr: {})",
        String::from_utf8_lossy(&out.stderr)
    );
    (out, input)
}

/// `graphopt optimize` on `contents` must exit 3 with `error: FILE:LINE:COL: …` on stderr, the
/// message containing `expected`, and write nothing.
#[track_caller]
fn assert_rejected(test: &str, name: &str, contents: &[u8], line: usize, expected: &str) {
    assert_rejected_with_limit(test, name, contents, line, expected, None);
}

#[track_caller]
fn assert_rejected_with_limit(
    test: &str,
    name: &str,
    contents: &[u8],
    line: usize,
    expected: &str,
    memory_kib: Option<u64>,
) {
    let (out, input) = run(test, name, contents, memory_kib);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(EXIT_INPUT), "{test}: {err}");
    let prefix = format!("error: {}:{line}:", input.display());
    let at = err
        .find(&prefix)
        .unwrap_or_else(|| panic!("{test}: no `{prefix}` in: {err}"));
    let rest = &err[at + prefix.len()..];
    let digits = rest.bytes().take_while(u8::is_ascii_digit).count();
    assert!(
        digits > 0 && rest[digits..].starts_with(": "),
        "{test}: no column after `{prefix}` in: {err}"
    );
    assert!(err.contains(expected), "{test}: no `{expected}` in: {err}");
    assert!(!err.contains("panicked"), "{test}: {err}");
}

/// Two poses, pose 0 fixed; `edge` is line 4.
fn se2_with_edge(edge: &str) -> String {
    format!("VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1 0 0\nFIX 0\n{edge}\n")
}

/// Two 3D poses, pose 0 fixed; `vertex` is line 2 and is joined to pose 0 by an edge.
fn se3_with_vertex(vertex: &str) -> String {
    format!(
        "VERTEX_SE3:QUAT 0 0 0 0 0 0 0 1\n{vertex}\nFIX 0\nEDGE_SE3:QUAT 0 1 1 0 0 0 0 0 1 \
         1 0 0 0 0 0 1 0 0 0 0 1 0 0 0 1 0 0 1 0 1\n"
    )
}

#[test]
fn truncated_lines() {
    assert_rejected(
        "truncated-edge",
        "bad.g2o",
        se2_with_edge("EDGE_SE2 0 1 1 0 0 100 0 0 100").as_bytes(),
        4,
        "found the end of the line",
    );
    assert_rejected(
        "truncated-vertex",
        "bad.g2o",
        b"VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1\n",
        2,
        "expected a number",
    );
    assert_rejected(
        "tag-only",
        "bad.g2o",
        b"VERTEX_SE2 0 0 0 0\nVERTEX_SE2\n",
        2,
        "vertex id",
    );
}

#[test]
fn extra_tokens() {
    assert_rejected(
        "extra-vertex",
        "bad.g2o",
        b"VERTEX_SE2 0 0 0 0 7\n",
        1,
        "expected the end of the line, found `7`",
    );
    assert_rejected(
        "extra-edge",
        "bad.g2o",
        se2_with_edge("EDGE_SE2 0 1 1 0 0 1 0 0 1 0 1 1").as_bytes(),
        4,
        "expected the end of the line",
    );
}

#[test]
fn full_information_matrix_is_extra_tokens() {
    // The non-symmetric 3×3 information [[1, 0, 0], [2, 1, 3], [0, 0, 1]] written in full
    // (9 entries) instead of as an upper triangle (6 entries): the reader takes the first six
    // as the triangle (here positive definite) and rejects the rest, so a non-symmetric matrix
    // is never silently mirrored.
    assert_rejected(
        "full-information",
        "bad.g2o",
        se2_with_edge("EDGE_SE2 0 1 1 0 0 1 0 0 2 1 3 0 0 1").as_bytes(),
        4,
        "expected the end of the line",
    );
}

#[test]
fn non_numeric_values() {
    assert_rejected(
        "letters",
        "bad.g2o",
        b"VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1 x 0\n",
        2,
        "expected a number (x y theta #2), found `x`",
    );
    assert_rejected(
        "two-points",
        "bad.g2o",
        b"VERTEX_SE2 0 1.0.3 0 0\n",
        1,
        "found `1.0.3`",
    );
    assert_rejected(
        "id-not-integer",
        "bad.g2o",
        b"VERTEX_SE2 0.5 0 0 0\n",
        1,
        "integer vertex id",
    );
    assert_rejected(
        "id-overflow",
        "bad.g2o",
        b"VERTEX_SE2 99999999999999999999 0 0 0\n",
        1,
        "integer vertex id",
    );
}

#[test]
fn nan_and_infinity() {
    for (test, value) in [
        ("nan", "nan"),
        ("NaN", "NaN"),
        ("inf", "inf"),
        ("minus-inf", "-inf"),
        ("overflow", "1e999"),
    ] {
        let text = format!("VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1 {value} 0\n");
        assert_rejected(
            test,
            "bad.g2o",
            text.as_bytes(),
            2,
            &format!("expected a finite number (x y theta #2), found `{value}`"),
        );
    }
    assert_rejected(
        "nan-information",
        "bad.g2o",
        se2_with_edge("EDGE_SE2 0 1 1 0 0 1 0 0 NaN 0 1").as_bytes(),
        4,
        "a finite number",
    );
}

#[test]
fn edges_to_undefined_vertices() {
    assert_rejected(
        "undefined",
        "bad.g2o",
        se2_with_edge("EDGE_SE2 0 7 1 0 0 1 0 0 1 0 1").as_bytes(),
        4,
        "expected the id of a defined vertex (vertex 7 is not defined), found `7`",
    );
    assert_rejected(
        "fix-undefined",
        "bad.g2o",
        b"VERTEX_SE2 0 0 0 0\nFIX 3\n",
        2,
        "FIX names vertex 3, which is not defined",
    );
    assert_rejected(
        "wrong-type",
        "bad.g2o",
        b"VERTEX_SE2 0 0 0 0\nVERTEX_XY 1 1 0\nEDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\n",
        3,
        "a vertex of type VertexSE2",
    );
}

#[test]
fn duplicate_vertex_ids() {
    assert_rejected(
        "duplicate",
        "bad.g2o",
        b"VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1 0 0\nVERTEX_XY 1 2 0\n",
        3,
        "a new vertex id (vertex 1 is already defined), found `1`",
    );
}

#[test]
fn self_loop_edges() {
    assert_rejected(
        "self-loop",
        "bad.g2o",
        se2_with_edge("EDGE_SE2 1 1 1 0 0 1 0 0 1 0 1").as_bytes(),
        4,
        "the edge connects vertex 1 to itself",
    );
}

#[test]
fn bad_quaternions() {
    assert_rejected(
        "zero-quaternion",
        "bad.g2o",
        se3_with_vertex("VERTEX_SE3:QUAT 1 1 0 0 0 0 0 0").as_bytes(),
        2,
        "a unit quaternion (pose qx qy qz qw has norm 0",
    );
    assert_rejected(
        "long-quaternion",
        "bad.g2o",
        se3_with_vertex("VERTEX_SE3:QUAT 1 1 0 0 0 0 0 2").as_bytes(),
        2,
        "has norm 2",
    );
    assert_rejected(
        "nan-quaternion",
        "bad.g2o",
        se3_with_vertex("VERTEX_SE3:QUAT 1 1 0 0 0 nan 0 1").as_bytes(),
        2,
        "found `nan`",
    );
}

#[test]
fn indefinite_information_matrices() {
    assert_rejected(
        "negative-diagonal",
        "bad.g2o",
        se2_with_edge("EDGE_SE2 0 1 1 0 0 1 0 0 -1 0 1").as_bytes(),
        4,
        "a positive semi-definite information matrix",
    );
    // Positive diagonal, but [[1, 2], [2, 1]] has the eigenvalue −1.
    assert_rejected(
        "indefinite",
        "bad.g2o",
        se2_with_edge("EDGE_SE2 0 1 1 0 0 1 2 0 1 0 1").as_bytes(),
        4,
        "a positive semi-definite information matrix",
    );
}

#[test]
fn empty_file_is_nothing_to_optimize() {
    for (test, text) in [
        ("empty", ""),
        ("blank", "\n\n   \n"),
        ("comments", "# nothing here\n"),
    ] {
        let (out, input) = run(test, "empty.g2o", text.as_bytes(), None);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(EXIT_OPTIMIZE), "{test}: {err}");
        assert!(
            err.contains(&format!("{}: the graph has no edges", input.display())),
            "{test}: {err}"
        );
    }
}

#[test]
fn binary_files() {
    let mut not_utf8 = b"VERTEX_SE2 0 0 0 0\n".to_vec();
    not_utf8.extend_from_slice(&[0x7f, 0x45, 0x4c, 0x46, 0xff, 0xfe, 0x00, b'\n']);
    assert_rejected("not-utf8", "bad.g2o", &not_utf8, 2, "is the file binary?");
    assert_rejected(
        "nul-bytes",
        "bad.g2o",
        b"\0\0\0\0\0\0\0\0",
        1,
        "this line holds NUL bytes",
    );
    // Deterministic pseudo-random bytes (xorshift).
    let mut x = 0x9e37_79b9_7f4a_7c15u64;
    let noise: Vec<u8> = (0..4096)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 56) as u8
        })
        .collect();
    let (out, _) = run("noise", "noise.g2o", &noise, None);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(EXIT_INPUT), "{err}");
    assert!(err.contains("is the file binary?"), "{err}");
}

/// A valid BAL body for 1 camera, 1 point, 1 observation (after the header), with numbers
/// long enough that the file could hold a few more values: the header's counts pass the
/// size check and the mismatch is found in the body.
const BAL_BODY: &str = "0 0 1.0000000 2.0000000\n0.0000000\n0.0000000\n0.0000000\n\
                        0.0000000\n0.0000000\n-5.0000000\n500.00000\n0.0000000\n0.0000000\n\
                        1.0000000\n2.0000000\n3.0000000\n";

#[test]
fn bal_counts_that_do_not_match_the_body() {
    assert_rejected(
        "bal-too-few",
        "bad.bal",
        format!("1 1 2\n{BAL_BODY}").as_bytes(),
        3,
        "camera index of observation 1",
    );
    assert_rejected(
        "bal-truncated",
        "bad.bal",
        format!("1 1 1\n{}", &BAL_BODY[..BAL_BODY.len() - 30]).as_bytes(),
        12,
        "the file ends here: is it truncated?",
    );
    assert_rejected(
        "bal-too-many",
        "bad.bal",
        format!("1 1 1\n{BAL_BODY}4\n").as_bytes(),
        15,
        "expected the end of the file",
    );
    assert_rejected(
        "bal-index",
        "bad.bal",
        format!("1 1 1\n{}", BAL_BODY.replacen("0 0", "0 3", 1)).as_bytes(),
        2,
        "point index of observation 0 below 1",
    );
    assert_rejected(
        "bal-nan",
        "bad.bal",
        format!("1 1 1\n{}", BAL_BODY.replacen("1.0000000", "nan", 1)).as_bytes(),
        2,
        "a finite number (x of observation 0)",
    );
}

#[test]
fn bal_absurd_counts_allocate_nothing() {
    // A billion of everything in a 40-byte file: rejected from the header, before any
    // allocation for them, with the address space capped at 512 MiB (a `Vec` of a billion
    // observations alone would need 32 GB).
    assert_rejected_with_limit(
        "bal-huge",
        "huge.bal",
        b"1000000000 1000000000 1000000000\n0 0 1 2\n",
        1,
        "counts that fit the file",
        Some(512 * 1024),
    );
    assert_rejected_with_limit(
        "bal-overflow",
        "huge.bal",
        format!("{m} {m} {m}\n", m = usize::MAX).as_bytes(),
        1,
        "more than 2^64",
        Some(512 * 1024),
    );
}
