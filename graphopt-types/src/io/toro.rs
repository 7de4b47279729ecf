//! The TORO text format (the classic pose-graph datasets: `intel.graph`, `w10000.graph`,
//! `sphere_bignoise.graph`, …), read into the same [`G2oGraph`] as g2o files.
//!
//! ```text
//! VERTEX2 id x y θ
//! EDGE2   i j dx dy dθ  I_xx I_xy I_yy I_θθ I_xθ I_yθ
//! VERTEX3 id x y z roll pitch yaw
//! EDGE3   i j dx dy dz droll dpitch dyaw  I₁₁ I₁₂ … I₁₆ I₂₂ … I₆₆   (upper triangle, row-major)
//! ```
//!
//! **2D.** Poses and measurements are g2o's `VERTEX_SE2` / `EDGE_SE2`; only the order of the
//! information entries differs (TORO lists `xx xy yy θθ xθ yθ`).
//!
//! **3D.** Rotations are roll-pitch-yaw, `R = Rz(yaw)·Ry(pitch)·Rx(roll)`; the poses become
//! [`VertexSE3`] and the edges [`EdgeSE3`]. TORO's information is over `(t, roll, pitch,
//! yaw)`, while `EdgeSE3`'s error is `(t, q.xyz)`, whose rotational part is about half the
//! rotation angle (`q.xyz ≈ θ/2`): to first order at the measurement the information becomes
//! `Ω' = Sᵀ Ω S` with `S = diag(1, 1, 1, 2, 2, 2)` (angles = 2·q.xyz, roll/pitch/yaw ≈ the
//! rotation vector for small angles), which keeps chi2 in the same units. The writer applies
//! the inverse, so a TORO file round-trips to within rounding.
//!
//! The format has no FIX line and no other types: a graph with other vertex or edge types
//! cannot be written as TORO ([`to_text`] says which).

use std::fmt::Write as _;

use graphopt_core::{AnyVertexId, GraphError};
use nalgebra::{Matrix3, Matrix6, UnitQuaternion, Vector3};

use super::g2o::{new_vertex_id, G2oGraph, Tags};
use super::{write_numbers, Fields, ParseError};
use crate::se2::SE2;
use crate::se3::SE3;
use crate::{EdgeSE2, EdgeSE3, VertexSE2, VertexSE3};

/// The tags of a TORO file.
pub const TAGS: [&str; 4] = ["VERTEX2", "EDGE2", "VERTEX3", "EDGE3"];

/// Whether `bytes` looks like a TORO file: its first tag (skipping blank and `#` lines) is one
/// of [`TAGS`]. Cheap: reads only up to that line.
pub fn looks_like_toro(bytes: &[u8]) -> bool {
    for raw in bytes.split(|&b| b == b'\n') {
        let Ok(line) = std::str::from_utf8(raw) else {
            return false;
        };
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let tag = line.split_whitespace().next().unwrap_or("");
        return TAGS.contains(&tag);
    }
    false
}

/// The tag table of TORO files (line readers for the four tags).
pub fn tags() -> Tags {
    let mut t = Tags::empty();
    t.line("VERTEX2", read_vertex2)
        .line("EDGE2", read_edge2)
        .line("VERTEX3", read_vertex3)
        .line("EDGE3", read_edge3);
    t
}

/// Parses TORO text (see the module docs).
pub fn parse_bytes(bytes: &[u8]) -> Result<G2oGraph, ParseError> {
    G2oGraph::parse_bytes(bytes, &tags())
}

/// `S = diag(1, 1, 1, 2, 2, 2)`: angles ≈ 2·q.xyz.
fn angle_scale() -> Matrix6<f64> {
    Matrix6::from_diagonal(&nalgebra::Vector6::new(1.0, 1.0, 1.0, 2.0, 2.0, 2.0))
}

/// Two ids of defined vertices of type `V`.
fn edge_ids<V: graphopt_core::Vertex>(
    g: &G2oGraph,
    f: &mut Fields<'_>,
    tag: &str,
) -> Result<(graphopt_core::VertexId<V>, graphopt_core::VertexId<V>), ParseError> {
    let mut out = [None, None];
    let mut first = None;
    for (k, slot) in out.iter_mut().enumerate() {
        let tok = f.token_with(&|| format!("vertex id #{} of the edge", k + 1))?;
        let id: i64 = tok
            .parse()
            .map_err(|_| f.error_at(tok, "an integer vertex id"))?;
        let any: AnyVertexId = *g.by_id.get(&id).ok_or_else(|| {
            f.error_at(
                tok,
                format!("the id of a defined vertex (vertex {id} is not defined)"),
            )
        })?;
        if first == Some(id) {
            return Err(f.error_at(
                tok,
                format!("two different vertices (the edge connects vertex {id} to itself)"),
            ));
        }
        first = Some(id);
        *slot = Some(g.graph.typed::<V>(any).ok_or_else(|| {
            f.error_at(
                tok,
                format!(
                    "a vertex of the pose type {tag} connects (vertex {id} is a {})",
                    g.graph
                        .vertex_type_name(any)
                        .rsplit("::")
                        .next()
                        .unwrap_or("")
                ),
            )
        })?);
    }
    Ok((out[0].expect("set"), out[1].expect("set")))
}

fn add_edge_error(f: &Fields<'_>, e: GraphError) -> ParseError {
    f.error_line(format!("a valid edge ({e})"))
}

fn read_vertex2(g: &mut G2oGraph, f: &mut Fields<'_>) -> Result<(), ParseError> {
    let id = new_vertex_id(g, f)?;
    let [x, y, t] = f.array::<3>("x y theta")?;
    f.finish()?;
    g.add_vertex(id, VertexSE2::new(x, y, t));
    Ok(())
}

/// TORO's `xx xy yy θθ xθ yθ`, checked positive semi-definite.
fn info2(f: &mut Fields<'_>) -> Result<Matrix3<f64>, ParseError> {
    let first = f.peek_token().unwrap_or("");
    let [xx, xy, yy, tt, xt, yt] = f.array::<6>("information (xx xy yy tt xt yt)")?;
    let m = Matrix3::new(xx, xy, xt, xy, yy, yt, xt, yt, tt);
    if !super::is_psd(&m) {
        return Err(f.error_at(first, "a positive semi-definite information matrix"));
    }
    Ok(m)
}

fn read_edge2(g: &mut G2oGraph, f: &mut Fields<'_>) -> Result<(), ParseError> {
    let (i, j) = edge_ids::<VertexSE2>(g, f, "EDGE2")?;
    let [x, y, t] = f.array::<3>("measurement dx dy dtheta")?;
    let info = info2(f)?;
    f.finish()?;
    g.graph
        .add_edge(EdgeSE2::new(i, j, SE2::new(x, y, t), info))
        .map_err(|e| add_edge_error(f, e))?;
    Ok(())
}

fn se3_rpy(v: &[f64; 6]) -> SE3 {
    SE3::new(
        Vector3::new(v[0], v[1], v[2]),
        UnitQuaternion::from_euler_angles(v[3], v[4], v[5]),
    )
}

fn read_vertex3(g: &mut G2oGraph, f: &mut Fields<'_>) -> Result<(), ParseError> {
    let id = new_vertex_id(g, f)?;
    let v = f.array::<6>("x y z roll pitch yaw")?;
    f.finish()?;
    g.add_vertex(id, VertexSE3(se3_rpy(&v)));
    Ok(())
}

fn read_edge3(g: &mut G2oGraph, f: &mut Fields<'_>) -> Result<(), ParseError> {
    let (i, j) = edge_ids::<VertexSE3>(g, f, "EDGE3")?;
    let z = f.array::<6>("measurement dx dy dz droll dpitch dyaw")?;
    let info = f.upper_triangle::<6>("information")?;
    f.finish()?;
    let s = angle_scale();
    g.graph
        .add_edge(EdgeSE3::new(i, j, se3_rpy(&z), s * info * s))
        .map_err(|e| add_edge_error(f, e))?;
    Ok(())
}

/// Why a graph cannot be written as TORO.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("the TORO format holds only 2D and 3D poses and the edges between them; this graph also has {0}")]
pub struct NotToro(pub String);

fn rpy(q: &UnitQuaternion<f64>) -> [f64; 3] {
    let (r, p, y) = q.euler_angles();
    [r, p, y]
}

/// The TORO text of a graph made only of [`VertexSE2`] / [`EdgeSE2`] and [`VertexSE3`] /
/// [`EdgeSE3`]: vertices in insertion order, then edges by type. Fixed vertices are not
/// recorded (TORO has no FIX line).
pub fn to_text(g: &G2oGraph) -> Result<String, NotToro> {
    let graph = &g.graph;
    let poses = graph.vertices_of::<VertexSE2>().len() + graph.vertices_of::<VertexSE3>().len();
    if poses != graph.num_vertices() {
        let other = graph
            .vertex_counts()
            .into_iter()
            .find(|(t, _)| !t.ends_with("::VertexSE2") && !t.ends_with("::VertexSE3"))
            .map(|(t, n)| format!("{n} vertices of type {t}"))
            .unwrap_or_default();
        return Err(NotToro(other));
    }
    let e2 = graph.edges_of::<EdgeSE2, 3, 6>();
    let e3 = graph.edges_of::<EdgeSE3, 6, 12>();
    if e2.len() + e3.len() != graph.num_edges() {
        let other = graph
            .edge_counts()
            .into_iter()
            .find(|(t, _)| !t.ends_with("::EdgeSE2") && !t.ends_with("::EdgeSE3"))
            .map(|(t, n)| format!("{n} edges of type {t}"))
            .unwrap_or_default();
        return Err(NotToro(other));
    }
    let mut out = String::new();
    for v in 0..graph.num_vertices() {
        let id = graph.any_vertex(v).expect("in range");
        let fid = g.file_ids[v];
        if let Some(h) = graph.typed::<VertexSE2>(id) {
            let _ = write!(out, "VERTEX2 {fid}");
            write_numbers(&mut out, graph.vertex(h).0.to_vector().as_slice());
        } else if let Some(h) = graph.typed::<VertexSE3>(id) {
            let p = &graph.vertex(h).0;
            let _ = write!(out, "VERTEX3 {fid}");
            write_numbers(&mut out, p.translation().as_slice());
            write_numbers(&mut out, &rpy(p.rotation()));
        }
        out.push('\n');
    }
    for e in e2 {
        let m = &e.information;
        let _ = write!(out, "EDGE2 {} {}", g.file_id(e.ids.0), g.file_id(e.ids.1));
        write_numbers(&mut out, e.measurement.to_vector().as_slice());
        write_numbers(
            &mut out,
            &[
                m[(0, 0)],
                m[(0, 1)],
                m[(1, 1)],
                m[(2, 2)],
                m[(0, 2)],
                m[(1, 2)],
            ],
        );
        out.push('\n');
    }
    let s_inv = angle_scale().try_inverse().expect("diagonal");
    for e in e3 {
        let _ = write!(out, "EDGE3 {} {}", g.file_id(e.ids.0), g.file_id(e.ids.1));
        write_numbers(&mut out, e.measurement.translation().as_slice());
        write_numbers(&mut out, &rpy(e.measurement.rotation()));
        super::write_upper_triangle(&mut out, &(s_inv * e.information * s_inv));
        out.push('\n');
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT2: &str =
        "# a square\nVERTEX2 0 0 0 0\nVERTEX2 1 1 0 1.5707963\nVERTEX2 2 1 1 3.14\n\
EDGE2 0 1 1 0 1.57 10 1 20 30 2 3\nEDGE2 1 2 1 0 1.57 10 0 10 10 0 0\n";

    #[test]
    fn detects_toro_by_first_tag() {
        assert!(looks_like_toro(TEXT2.as_bytes()));
        assert!(looks_like_toro(b"\n# c\nEDGE3 0 1"));
        assert!(!looks_like_toro(b"VERTEX_SE2 0 0 0 0\n"));
        assert!(!looks_like_toro(b"3 4 5\n"));
    }

    #[test]
    fn reads_2d_with_toro_information_order() {
        let g = parse_bytes(TEXT2.as_bytes()).unwrap();
        assert_eq!(g.graph.num_vertices(), 3);
        let e = &g.graph.edges_of::<EdgeSE2, 3, 6>()[0];
        let m = e.information;
        assert_eq!(
            [
                m[(0, 0)],
                m[(0, 1)],
                m[(1, 1)],
                m[(2, 2)],
                m[(0, 2)],
                m[(1, 2)]
            ],
            [10.0, 1.0, 20.0, 30.0, 2.0, 3.0]
        );
        assert_eq!(m, m.transpose());
        // Round trip: the written text reads back to the same graph, bit for bit.
        let text = to_text(&g).unwrap();
        let back = parse_bytes(text.as_bytes()).unwrap();
        assert_eq!(to_text(&back).unwrap(), text);
        assert_eq!(back.graph.edges_of::<EdgeSE2, 3, 6>()[0].information, m);
        assert_eq!(back.graph.chi2(), g.graph.chi2());
    }

    #[test]
    fn reads_3d_roll_pitch_yaw_and_scales_the_information() {
        let text = "VERTEX3 0 0 0 0 0 0 0\nVERTEX3 1 1 2 3 0.1 0.2 0.3\n\
EDGE3 0 1 1 2 3 0.1 0.2 0.3 1 0 0 0 0 0 1 0 0 0 0 1 0 0 0 4 0 0 4 0 4\n";
        let g = parse_bytes(text.as_bytes()).unwrap();
        let v = g.graph.vertex(g.id::<VertexSE3>(1).unwrap());
        let expect = UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3);
        assert!(v.0.rotation().angle_to(&expect) < 1e-15);
        let e = &g.graph.edges_of::<EdgeSE3, 6, 12>()[0];
        assert_eq!(e.information[(0, 0)], 1.0);
        assert_eq!(e.information[(3, 3)], 16.0);
        // The measurement equals the relative pose: chi2 zero.
        assert!(g.graph.chi2() < 1e-20);
        let out = to_text(&g).unwrap();
        let back = parse_bytes(out.as_bytes()).unwrap();
        let b = &back.graph.edges_of::<EdgeSE3, 6, 12>()[0];
        assert!((b.information - e.information).abs().max() < 1e-12);
        assert!(b.measurement.rotation().angle_to(e.measurement.rotation()) < 1e-15);
    }

    fn err(text: &[u8]) -> ParseError {
        match parse_bytes(text) {
            Ok(_) => panic!("parsed"),
            Err(e) => e,
        }
    }

    #[test]
    fn errors_name_line_and_token() {
        let e = err(b"VERTEX2 0 0 0 0\nEDGE2 0 7 1 0 0 1 0 1 1 0 0\n");
        assert_eq!((e.line, e.column, e.token.as_str()), (2, 9, "7"));
        let e = err(b"VERTEX2 0 0 0 0\nVERTEX2 1 0 x 0\n");
        assert_eq!((e.line, e.token.as_str()), (2, "x"));
        let e = err(b"VERTEX2 0 0 0 0\nVERTEX2 1 0 0 0\nEDGE2 0 1 1 0 0 -1 0 1 1 0 0\n");
        assert_eq!((e.line, e.token.as_str()), (3, "-1"));
        let e = err(b"VERTEX2 0 0 0 0\nVERTEX3 1 0 0 0 0 0 0\nEDGE2 0 1 1 0 0 1 0 1 1 0 0\n");
        assert_eq!((e.line, e.token.as_str()), (3, "1"));
    }
}
