//! g2o tags of the 3D types: `VERTEX_SE3:QUAT`, `EDGE_SE3:QUAT`, `VERTEX_TRACKXYZ`,
//! `EDGE_SE3_TRACKXYZ`, `EDGE_SE3_PRIOR`, `EDGE_POINTXYZ`, `VERTEX_SE3:EXPMAP`,
//! `EDGE_SE3:EXPMAP`, and the parameter line `PARAMS_SE3OFFSET id x y z qx qy qz qw`.
//!
//! Poses are written `x y z qx qy qz qw`; information matrices as their upper triangle,
//! row-major (21 entries for 6×6, 6 for 3×3). Quaternions are normalized on read; one whose
//! norm is off by more than [`QUATERNION_NORM_TOLERANCE`] (or zero, or not finite) is an error
//! naming the line and its first component.

use graphopt_core::VertexId;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use super::{
    EdgePointXYZ, EdgeSE3, EdgeSE3Expmap, EdgeSE3PointXYZ, EdgeSE3Prior, VertexPointXYZ, VertexSE3,
    VertexSE3Expmap,
};
use crate::io::g2o::{G2oEdge, G2oGraph, G2oVertex, ReadContext, WriteContext};
use crate::io::{write_numbers, write_upper_triangle, Fields, ParseError};
use crate::se3::SE3;

/// Tag of the sensor-offset parameter line.
pub const SE3_OFFSET_TAG: &str = "PARAMS_SE3OFFSET";

/// Largest accepted `|‖q‖ − 1|` of a quaternion in a file.
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;

/// Reads `qx qy qz qw` as a unit quaternion (normalized unless already unit to rounding).
fn read_quaternion(f: &mut Fields<'_>, what: &str) -> Result<UnitQuaternion<f64>, ParseError> {
    const NAMES: [&str; 4] = ["qx", "qy", "qz", "qw"];
    let mut toks = [""; 4];
    let mut v = [0.0; 4];
    for k in 0..4 {
        let expected = || format!("a number ({what} {})", NAMES[k]);
        let tok = f.token_with(&expected)?;
        match tok.parse::<f64>() {
            Ok(x) if x.is_finite() => v[k] = x,
            _ => return Err(f.error_at(tok, expected())),
        }
        toks[k] = tok;
    }
    let q = Quaternion::new(v[3], v[0], v[1], v[2]);
    let n = q.norm();
    if (n - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        return Err(f.error_at(
            toks[0],
            format!(
                "a unit quaternion ({what} qx qy qz qw has norm {n}, more than \
                 {QUATERNION_NORM_TOLERANCE} away from 1)"
            ),
        ));
    }
    if (n - 1.0).abs() <= 4.0 * f64::EPSILON {
        // Already unit to rounding: keep it bit for bit, so that read(write(g)) == g.
        Ok(UnitQuaternion::new_unchecked(q))
    } else {
        Ok(UnitQuaternion::new_unchecked(q / n))
    }
}

/// Reads `x y z qx qy qz qw`.
fn read_pose(f: &mut Fields<'_>, what: &str) -> Result<SE3, ParseError> {
    // `array`'s messages, formatted only on an error.
    let mut t = [0.0; 3];
    for (i, v) in t.iter_mut().enumerate() {
        *v = f.f64_described(&|| format!("{what} x y z #{}", i + 1))?;
    }
    let [x, y, z] = t;
    let q = read_quaternion(f, what)?;
    Ok(SE3::new(Vector3::new(x, y, z), q))
}

/// Reads `x y z qx qy qz qw` and inverts it (the camera-to-world poses and inverse measurements
/// of the `:EXPMAP` tags). A finite pose whose inverse is not (a translation near `f64::MAX`,
/// rotated) is an error: it would give a NaN estimate that cannot be written back.
fn read_inverse_pose(f: &mut Fields<'_>, what: &str) -> Result<SE3, ParseError> {
    let inverse = read_pose(f, what)?.inverse();
    if !inverse.to_vector_qt().iter().all(|v| v.is_finite()) {
        return Err(f.error_line(format!(
            "a pose whose inverse is finite ({what}: the translation is too large to invert)"
        )));
    }
    Ok(inverse)
}

fn write_pose(out: &mut String, t: &SE3) {
    write_numbers(out, &t.to_vector_qt());
}

/// Reads a parameter id and resolves it to a `PARAMS_SE3OFFSET` defined earlier in the file.
fn read_offset(f: &mut Fields<'_>, ctx: &ReadContext) -> Result<(i64, SE3), ParseError> {
    let tok = f.token("an integer parameter id")?;
    let id: i64 = tok
        .parse()
        .map_err(|_| f.error_at(tok, "an integer parameter id"))?;
    match ctx.params.get(&id) {
        Some((tag, values)) if tag == SE3_OFFSET_TAG && values.len() == 7 => {
            let v: [f64; 7] = values.as_slice().try_into().expect("length checked");
            Ok((id, SE3::from_vector_qt(&v)))
        }
        Some((tag, _)) => Err(f.error_at(
            tok,
            format!("the id of a {SE3_OFFSET_TAG} (parameter {id} is a {tag})"),
        )),
        None => Err(f.error_at(
            tok,
            format!(
                "the id of a {SE3_OFFSET_TAG} defined on an earlier line (parameter {id} is \
                 not defined)"
            ),
        )),
    }
}

/// Reads a `PARAMS_SE3OFFSET id x y z qx qy qz qw` line into the graph's parameters.
fn read_se3_offset_line(g: &mut G2oGraph, f: &mut Fields<'_>) -> Result<(), ParseError> {
    let tok = f.token("an integer parameter id")?;
    let id: i64 = tok
        .parse()
        .map_err(|_| f.error_at(tok, "an integer parameter id"))?;
    if g.context.params.contains_key(&id) {
        return Err(f.error_at(
            tok,
            format!("a new parameter id (parameter {id} is already defined)"),
        ));
    }
    let offset = read_pose(f, "offset")?;
    f.finish()?;
    set_se3_offset(g, id, &offset);
    Ok(())
}

/// Defines (or replaces) the `PARAMS_SE3OFFSET` with file id `id`, as edges built in code with
/// that `offset_id` need for the file to be readable.
pub fn set_se3_offset(g: &mut G2oGraph, id: i64, offset: &SE3) {
    g.context.params.insert(
        id,
        (SE3_OFFSET_TAG.to_string(), offset.to_vector_qt().to_vec()),
    );
}

/// Registers the parameter lines of the 3D types.
pub(crate) fn register_params(tags: &mut crate::io::g2o::Tags) {
    tags.line(SE3_OFFSET_TAG, read_se3_offset_line);
}

impl G2oVertex for VertexSE3 {
    const TAG: &'static str = "VERTEX_SE3:QUAT";
    fn read_g2o(f: &mut Fields<'_>) -> Result<Self, ParseError> {
        Ok(Self(read_pose(f, "pose")?))
    }
    fn write_g2o(&self, out: &mut String) {
        write_pose(out, &self.0);
    }
}

impl G2oVertex for VertexPointXYZ {
    const TAG: &'static str = "VERTEX_TRACKXYZ";
    fn read_g2o(f: &mut Fields<'_>) -> Result<Self, ParseError> {
        let [x, y, z] = f.array::<3>("x y z")?;
        Ok(Self::new(x, y, z))
    }
    fn write_g2o(&self, out: &mut String) {
        write_numbers(out, self.0.as_slice());
    }
}

/// The file holds the camera-to-world transform, the inverse of the estimate (as g2o).
impl G2oVertex for VertexSE3Expmap {
    const TAG: &'static str = "VERTEX_SE3:EXPMAP";
    fn read_g2o(f: &mut Fields<'_>) -> Result<Self, ParseError> {
        Ok(Self(read_inverse_pose(f, "camera-to-world pose")?))
    }
    fn write_g2o(&self, out: &mut String) {
        write_pose(out, &self.0.inverse());
    }
}

impl G2oEdge<6, 12> for EdgeSE3 {
    const TAG: &'static str = "EDGE_SE3:QUAT";
    fn read_g2o(
        (i, j): (VertexId<VertexSE3>, VertexId<VertexSE3>),
        f: &mut Fields<'_>,
        _: &ReadContext,
    ) -> Result<Self, ParseError> {
        let z = read_pose(f, "measurement")?;
        let info = f.upper_triangle::<6>("information")?;
        Ok(Self::new(i, j, z, info))
    }
    fn write_g2o(&self, out: &mut String, _: &WriteContext<'_>) {
        write_pose(out, &self.measurement);
        write_upper_triangle(out, &self.information);
    }
}

/// The file holds the inverse of the measurement, `C⁻¹` (as g2o).
impl G2oEdge<6, 12> for EdgeSE3Expmap {
    const TAG: &'static str = "EDGE_SE3:EXPMAP";
    fn read_g2o(
        (i, j): (VertexId<VertexSE3Expmap>, VertexId<VertexSE3Expmap>),
        f: &mut Fields<'_>,
        _: &ReadContext,
    ) -> Result<Self, ParseError> {
        let z = read_inverse_pose(f, "inverse measurement")?;
        let info = f.upper_triangle::<6>("information")?;
        Ok(Self::new(i, j, z, info))
    }
    fn write_g2o(&self, out: &mut String, _: &WriteContext<'_>) {
        write_pose(out, &self.measurement.inverse());
        write_upper_triangle(out, &self.information);
    }
}

impl G2oEdge<6, 6> for EdgeSE3Prior {
    const TAG: &'static str = "EDGE_SE3_PRIOR";
    fn read_g2o(
        (i,): (VertexId<VertexSE3>,),
        f: &mut Fields<'_>,
        ctx: &ReadContext,
    ) -> Result<Self, ParseError> {
        let (pid, offset) = read_offset(f, ctx)?;
        let z = read_pose(f, "measurement")?;
        let info = f.upper_triangle::<6>("information")?;
        Ok(Self::new(i, z, info, pid, offset))
    }
    fn write_g2o(&self, out: &mut String, _: &WriteContext<'_>) {
        out.push_str(&format!(" {}", self.offset_id));
        write_pose(out, &self.measurement);
        write_upper_triangle(out, &self.information);
    }
}

impl G2oEdge<3, 9> for EdgeSE3PointXYZ {
    const TAG: &'static str = "EDGE_SE3_TRACKXYZ";
    fn read_g2o(
        (i, j): (VertexId<VertexSE3>, VertexId<VertexPointXYZ>),
        f: &mut Fields<'_>,
        ctx: &ReadContext,
    ) -> Result<Self, ParseError> {
        let (pid, offset) = read_offset(f, ctx)?;
        let [x, y, z] = f.array::<3>("measurement x y z")?;
        let info = f.upper_triangle::<3>("information")?;
        Ok(Self::new(i, j, Vector3::new(x, y, z), info, pid, offset))
    }
    fn write_g2o(&self, out: &mut String, _: &WriteContext<'_>) {
        out.push_str(&format!(" {}", self.offset_id));
        write_numbers(out, self.measurement.as_slice());
        write_upper_triangle(out, &self.information);
    }
}

impl G2oEdge<3, 6> for EdgePointXYZ {
    const TAG: &'static str = "EDGE_POINTXYZ";
    fn read_g2o(
        (i, j): (VertexId<VertexPointXYZ>, VertexId<VertexPointXYZ>),
        f: &mut Fields<'_>,
        _: &ReadContext,
    ) -> Result<Self, ParseError> {
        let [x, y, z] = f.array::<3>("measurement dx dy dz")?;
        let info = f.upper_triangle::<3>("information")?;
        Ok(Self::new(i, j, Vector3::new(x, y, z), info))
    }
    fn write_g2o(&self, out: &mut String, _: &WriteContext<'_>) {
        write_numbers(out, self.measurement.as_slice());
        write_upper_triangle(out, &self.information);
    }
}
