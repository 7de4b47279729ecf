//! g2o tags of the Sim(3) types, as g2o's `types_seven_dof_expmap.cpp` reads and writes them:
//!
//! ```text
//! VERTEX_SIM3:EXPMAP id  ω₁ ω₂ ω₃ υ₁ υ₂ υ₃ σ  fx fy cx cy
//! EDGE_SIM3:EXPMAP   i j ω₁ ω₂ ω₃ υ₁ υ₂ υ₃ σ  Ω (28 entries, upper triangle, row-major)
//! ```
//!
//! The seven numbers are `log` of the **inverse**: camera-to-world for a vertex (the estimate
//! is `exp(v)⁻¹`), `Sᵢⱼ` for an edge (the measurement is `exp(v)⁻¹ = Sⱼᵢ`). A vertex line may
//! stop after the seven numbers (g2o leaves the intrinsics at `fx = fy = 1`, `cx = cy = 0`);
//! the writer always writes all eleven. Because the file holds a logarithm, a round trip
//! reproduces the estimate to rounding (relative `10⁻¹⁵`), not bit for bit.

use graphopt_core::nalgebra::SVector;
use graphopt_core::VertexId;

use super::{EdgeSim3, Sim3, VertexSim3Expmap};
use crate::io::g2o::{G2oEdge, G2oVertex, ReadContext, WriteContext};
use crate::io::{write_numbers, write_upper_triangle, Fields, ParseError};

/// Reads `ω υ σ` and returns `exp(·)⁻¹`, which must be a finite similarity whose logarithm
/// (what the writer writes back) is finite too.
fn read_inverse_exp(f: &mut Fields<'_>, what: &str) -> Result<Sim3, ParseError> {
    let first = f.peek_token().unwrap_or("");
    let v = f.array::<7>(&format!("{what} ω₁ ω₂ ω₃ υ₁ υ₂ υ₃ σ"))?;
    let s = Sim3::exp(&SVector::<f64, 7>::from_column_slice(&v))
        .inverse()
        .normalized();
    if !s.is_valid() || !s.inverse().log().iter().all(|x| x.is_finite()) {
        return Err(f.error_at(
            first,
            format!(
                "a similarity of finite scale and translation ({what}: exp of these seven \
                 numbers overflows)"
            ),
        ));
    }
    Ok(s)
}

/// The file holds `log` of the camera-to-world similarity, the inverse of the estimate.
impl G2oVertex for VertexSim3Expmap {
    const TAG: &'static str = "VERTEX_SIM3:EXPMAP";
    fn read_g2o(f: &mut Fields<'_>) -> Result<Self, ParseError> {
        let mut v = Self::new(read_inverse_exp(f, "camera-to-world")?);
        if f.peek_token().is_some() {
            v.focal_length = f.array::<2>("focal length fx fy")?;
            v.principal_point = f.array::<2>("principal point cx cy")?;
        }
        Ok(v)
    }
    fn write_g2o(&self, out: &mut String) {
        write_numbers(out, self.estimate.inverse().log().as_slice());
        write_numbers(out, &self.focal_length);
        write_numbers(out, &self.principal_point);
    }
}

/// The file holds `log(Sᵢⱼ)`, the inverse of the measurement.
impl G2oEdge<7, 14> for EdgeSim3 {
    const TAG: &'static str = "EDGE_SIM3:EXPMAP";
    fn read_g2o(
        (i, j): (VertexId<VertexSim3Expmap>, VertexId<VertexSim3Expmap>),
        f: &mut Fields<'_>,
        _: &ReadContext,
    ) -> Result<Self, ParseError> {
        let z = read_inverse_exp(f, "inverse measurement")?;
        let info = f.upper_triangle::<7>("information")?;
        Ok(Self::new(i, j, z, info))
    }
    fn write_g2o(&self, out: &mut String, _: &WriteContext<'_>) {
        write_numbers(out, self.measurement.inverse().log().as_slice());
        write_upper_triangle(out, &self.information);
    }
}
