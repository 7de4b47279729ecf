//! g2o tags of the 2D types: `VERTEX_SE2`, `VERTEX_XY`, `EDGE_SE2`, `EDGE_SE2_XY`,
//! `EDGE_PRIOR_SE2`.

use graphopt_core::VertexId;
use nalgebra::Vector2;

use super::{EdgeSE2, EdgeSE2PointXY, EdgeSE2Prior, VertexPointXY, VertexSE2};
use crate::io::g2o::{G2oEdge, G2oVertex, ReadContext, WriteContext};
use crate::io::{write_numbers, write_upper_triangle, Fields, ParseError};
use crate::se2::SE2;

fn read_se2(f: &mut Fields<'_>) -> Result<SE2, ParseError> {
    let [x, y, t] = f.array::<3>("x y theta")?;
    Ok(SE2::new(x, y, t))
}

impl G2oVertex for VertexSE2 {
    const TAG: &'static str = "VERTEX_SE2";
    fn read_g2o(f: &mut Fields<'_>) -> Result<Self, ParseError> {
        Ok(Self(read_se2(f)?))
    }
    fn write_g2o(&self, out: &mut String) {
        write_numbers(out, self.0.to_vector().as_slice());
    }
}

impl G2oVertex for VertexPointXY {
    const TAG: &'static str = "VERTEX_XY";
    fn read_g2o(f: &mut Fields<'_>) -> Result<Self, ParseError> {
        let [x, y] = f.array::<2>("x y")?;
        Ok(Self::new(x, y))
    }
    fn write_g2o(&self, out: &mut String) {
        write_numbers(out, self.0.as_slice());
    }
}

impl G2oEdge<3, 6> for EdgeSE2 {
    const TAG: &'static str = "EDGE_SE2";
    fn read_g2o(
        (i, j): (VertexId<VertexSE2>, VertexId<VertexSE2>),
        f: &mut Fields<'_>,
        _: &ReadContext,
    ) -> Result<Self, ParseError> {
        let z = read_se2(f)?;
        let info = f.upper_triangle::<3>("information")?;
        Ok(Self::new(i, j, z, info))
    }
    fn write_g2o(&self, out: &mut String, _: &WriteContext<'_>) {
        write_numbers(out, self.measurement.to_vector().as_slice());
        write_upper_triangle(out, &self.information);
    }
}

impl G2oEdge<2, 5> for EdgeSE2PointXY {
    const TAG: &'static str = "EDGE_SE2_XY";
    fn read_g2o(
        (i, j): (VertexId<VertexSE2>, VertexId<VertexPointXY>),
        f: &mut Fields<'_>,
        _: &ReadContext,
    ) -> Result<Self, ParseError> {
        let [x, y] = f.array::<2>("measurement x y")?;
        let info = f.upper_triangle::<2>("information")?;
        Ok(Self::new(i, j, Vector2::new(x, y), info))
    }
    fn write_g2o(&self, out: &mut String, _: &WriteContext<'_>) {
        write_numbers(out, self.measurement.as_slice());
        write_upper_triangle(out, &self.information);
    }
}

impl G2oEdge<3, 3> for EdgeSE2Prior {
    const TAG: &'static str = "EDGE_PRIOR_SE2";
    fn read_g2o(
        (i,): (VertexId<VertexSE2>,),
        f: &mut Fields<'_>,
        _: &ReadContext,
    ) -> Result<Self, ParseError> {
        let z = read_se2(f)?;
        let info = f.upper_triangle::<3>("information")?;
        Ok(Self::new(i, z, info))
    }
    fn write_g2o(&self, out: &mut String, _: &WriteContext<'_>) {
        write_numbers(out, self.measurement.to_vector().as_slice());
        write_upper_triangle(out, &self.information);
    }
}
