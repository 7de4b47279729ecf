//! Simulated worlds with ground truth, so the project needs no dataset of its own.
//!
//! Every simulator is deterministic for a given seed.

pub mod ba;
pub mod sim3;
pub mod world2d;
pub mod world3d;

/// The tag of the comment line that marks a false edge in a simulated ground-truth file:
/// `# FALSE_EDGE i j` (the file ids of the edge's two vertices). g2o readers skip it as a comment.
pub const FALSE_EDGE_TAG: &str = "FALSE_EDGE";

/// `text` followed by one `# FALSE_EDGE i j` line per pair.
pub(crate) fn with_false_edges(mut text: String, pairs: &[(i64, i64)]) -> String {
    use std::fmt::Write as _;
    for (i, j) in pairs {
        let _ = writeln!(text, "# {FALSE_EDGE_TAG} {i} {j}");
    }
    text
}

/// The false edges recorded in a ground-truth file written by `graphopt simulate
/// --ground-truth` (its `# FALSE_EDGE i j` lines), in file order.
///
/// ```
/// let text = "VERTEX_SE2 0 0 0 0\n# FALSE_EDGE 3 17\n# a comment\n";
/// assert_eq!(graphopt_types::sim::parse_false_edges(text), [(3, 17)]);
/// ```
pub fn parse_false_edges(text: &str) -> Vec<(i64, i64)> {
    text.lines()
        .filter_map(|line| {
            let mut t = line.trim_start().strip_prefix('#')?.split_whitespace();
            if t.next()? != FALSE_EDGE_TAG {
                return None;
            }
            Some((t.next()?.parse().ok()?, t.next()?.parse().ok()?))
        })
        .collect()
}

/// [`parse_false_edges`] of a file.
pub fn read_false_edges(path: &std::path::Path) -> std::io::Result<Vec<(i64, i64)>> {
    Ok(parse_false_edges(&std::fs::read_to_string(path)?))
}
