//! g2o tags of the pinhole edges: `PARAMS_CAMERAPARAMETERS id f cx cy baseline`,
//! `EDGE_PROJECT_XYZ2UV:EXPMAP point pose param u v Ω(3)` and
//! `EDGE_PROJECT_XYZ2UVU:EXPMAP point pose param u v u_right Ω(6)`, as g2o reads and writes
//! them (information as the upper triangle, row-major). An edge must name a
//! `PARAMS_CAMERAPARAMETERS` defined on an earlier line.

use graphopt_core::VertexId;
use nalgebra::{Vector2, Vector3};
use thiserror::Error;

use super::{CameraParameters, EdgeProjectXYZ2UV, EdgeProjectXYZ2UVU};
use crate::io::g2o::{G2oEdge, G2oGraph, ReadContext, Tags, WriteContext};
use crate::io::{write_numbers, write_upper_triangle, Fields, ParseError};
use crate::slam3d::{VertexPointXYZ, VertexSE3Expmap};

/// Tag of the camera parameter line.
pub const CAMERA_PARAMETERS_TAG: &str = "PARAMS_CAMERAPARAMETERS";

/// A camera with `fx ≠ fy` cannot be written as a `PARAMS_CAMERAPARAMETERS` line.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
#[error("{CAMERA_PARAMETERS_TAG} holds one focal length, but this camera has fx = {fx}, fy = {fy}")]
pub struct UnequalFocalLengths {
    /// Horizontal focal length.
    pub fx: f64,
    /// Vertical focal length.
    pub fy: f64,
}

/// Defines (or replaces) the `PARAMS_CAMERAPARAMETERS` with file id `id`, as edges built in
/// code with that `camera_id` need for the file to be readable. Fails (leaving `g`
/// unchanged) when `fx ≠ fy`, which the g2o line cannot express.
pub fn set_camera_parameters(
    g: &mut G2oGraph,
    id: i64,
    camera: &CameraParameters,
) -> Result<(), UnequalFocalLengths> {
    if camera.fx != camera.fy {
        return Err(UnequalFocalLengths {
            fx: camera.fx,
            fy: camera.fy,
        });
    }
    insert_camera(g, id, [camera.fx, camera.cx, camera.cy, camera.baseline]);
    Ok(())
}

/// Stores `[f, cx, cy, baseline]` as parameter block `id`.
fn insert_camera(g: &mut G2oGraph, id: i64, values: [f64; 4]) {
    g.context
        .params
        .insert(id, (CAMERA_PARAMETERS_TAG.to_string(), values.to_vec()));
}

/// Reads a `PARAMS_CAMERAPARAMETERS id f cx cy baseline` line into the graph's parameters.
fn read_camera_line(g: &mut G2oGraph, f: &mut Fields<'_>) -> Result<(), ParseError> {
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
    let focal = f.f64("focal length")?;
    let [cx, cy] = f.array::<2>("principal point")?;
    let baseline = f.f64("baseline")?;
    f.finish()?;
    insert_camera(g, id, [focal, cx, cy, baseline]);
    Ok(())
}

/// Reads a parameter id and resolves it to a `PARAMS_CAMERAPARAMETERS` defined earlier.
fn read_camera(
    f: &mut Fields<'_>,
    ctx: &ReadContext,
) -> Result<(i64, CameraParameters), ParseError> {
    let tok = f.token("an integer parameter id")?;
    let id: i64 = tok
        .parse()
        .map_err(|_| f.error_at(tok, "an integer parameter id"))?;
    match ctx.params.get(&id) {
        Some((tag, v)) if tag == CAMERA_PARAMETERS_TAG && v.len() == 4 => {
            Ok((id, CameraParameters::new(v[0], v[1], v[2], v[3])))
        }
        Some((tag, _)) => Err(f.error_at(
            tok,
            format!("the id of a {CAMERA_PARAMETERS_TAG} (parameter {id} is a {tag})"),
        )),
        None => Err(f.error_at(
            tok,
            format!(
                "the id of a {CAMERA_PARAMETERS_TAG} defined on an earlier line (parameter {id} \
                 is not defined)"
            ),
        )),
    }
}

/// Registers the camera parameter line.
pub(crate) fn register_params(tags: &mut Tags) {
    tags.line(CAMERA_PARAMETERS_TAG, read_camera_line);
}

impl G2oEdge<2, 9> for EdgeProjectXYZ2UV {
    const TAG: &'static str = "EDGE_PROJECT_XYZ2UV:EXPMAP";
    fn read_g2o(
        (i, j): (VertexId<VertexPointXYZ>, VertexId<VertexSE3Expmap>),
        f: &mut Fields<'_>,
        ctx: &ReadContext,
    ) -> Result<Self, ParseError> {
        let (pid, camera) = read_camera(f, ctx)?;
        let [u, v] = f.array::<2>("measurement u v")?;
        let info = f.upper_triangle::<2>("information")?;
        Ok(Self::new(i, j, Vector2::new(u, v), info, pid, camera))
    }
    fn write_g2o(&self, out: &mut String, _: &WriteContext<'_>) {
        out.push_str(&format!(" {}", self.camera_id));
        write_numbers(out, self.measurement.as_slice());
        write_upper_triangle(out, &self.information);
    }
}

impl G2oEdge<3, 9> for EdgeProjectXYZ2UVU {
    const TAG: &'static str = "EDGE_PROJECT_XYZ2UVU:EXPMAP";
    fn read_g2o(
        (i, j): (VertexId<VertexPointXYZ>, VertexId<VertexSE3Expmap>),
        f: &mut Fields<'_>,
        ctx: &ReadContext,
    ) -> Result<Self, ParseError> {
        let (pid, camera) = read_camera(f, ctx)?;
        let [u, v, ur] = f.array::<3>("measurement u v u_right")?;
        let info = f.upper_triangle::<3>("information")?;
        Ok(Self::new(i, j, Vector3::new(u, v, ur), info, pid, camera))
    }
    fn write_g2o(&self, out: &mut String, _: &WriteContext<'_>) {
        out.push_str(&format!(" {}", self.camera_id));
        write_numbers(out, self.measurement.as_slice());
        write_upper_triangle(out, &self.information);
    }
}
