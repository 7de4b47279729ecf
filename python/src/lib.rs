//! The `graphopt._graphopt` extension module: a thin PyO3 layer over `graphopt-problem`.
//!
//! Everything the command line decides (format detection, gauge, solver, guess, robust kernels,
//! marginals, writing) is decided by `graphopt_problem::Problem`; this file only converts
//! between NumPy arrays and the shipped vertex and edge types, and errors into exceptions.

use std::path::PathBuf;

use graphopt_core::{Edge, Vertex, VertexId};
use graphopt_problem::{
    AlgorithmKind, Format, Gauge, Guess, Model, Problem as Inner, ProblemError, Robust, Settings,
    SolverKind, SolverPrecision, Summary as InnerSummary,
};
use graphopt_types::io::g2o::G2oGraph;
use graphopt_types::io::ReadError;
use graphopt_types::sba::{set_camera_parameters, CameraParameters};
use graphopt_types::slam3d::set_se3_offset;
use graphopt_types::{
    EdgeBalProjection, EdgePointXYZ, EdgeProjectXYZ2UV, EdgeProjectXYZ2UVU, EdgeSE2,
    EdgeSE2PointXY, EdgeSE2Prior, EdgeSE3, EdgeSE3Expmap, EdgeSE3PointXYZ, EdgeSE3Prior,
    VertexBalCamera, VertexPointXY, VertexPointXYZ, VertexSE2, VertexSE3, VertexSE3Expmap, SE2,
    SE3,
};
use nalgebra::{Isometry3, Matrix4, SMatrix, Translation3, UnitQuaternion, Vector2, Vector3};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyKeyError, PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

create_exception!(
    graphopt,
    GraphoptError,
    PyException,
    "Base class of graphopt's errors."
);
create_exception!(
    graphopt,
    ParseError,
    GraphoptError,
    "A file could not be parsed: `file`, `line`, `column`, `token` and `expected` say where and what."
);
create_exception!(
    graphopt,
    OptimizationError,
    GraphoptError,
    "The optimization failed (singular system, unanchored graph, failed guess or marginals)."
);
create_exception!(
    graphopt,
    InputError,
    GraphoptError,
    "An id, option or array does not fit the problem."
);

/// The exception for a problem API error.
fn to_py(py: Python<'_>, e: ProblemError) -> PyErr {
    let msg = e.to_string();
    match &e {
        ProblemError::Read(ReadError::Parse { path, error }) => {
            let err = ParseError::new_err(msg);
            let v = err.value(py);
            let _ = v.setattr("file", path.display().to_string());
            let _ = v.setattr("line", error.line);
            let _ = v.setattr("column", error.column.max(1));
            let _ = v.setattr("token", error.token.clone());
            let _ = v.setattr("expected", error.expected.clone());
            err
        }
        ProblemError::Read(ReadError::Io { path, source }) => match source.raw_os_error() {
            Some(code) => {
                PyOSError::new_err((code, source.to_string(), path.display().to_string()))
            }
            None => PyOSError::new_err(msg),
        },
        ProblemError::Write(_) => PyOSError::new_err(msg),
        ProblemError::UnknownId { .. } => PyKeyError::new_err(msg),
        ProblemError::Unsupported(_) => InputError::new_err(msg),
        ProblemError::Optimize { .. }
        | ProblemError::Guess { .. }
        | ProblemError::Marginals { .. } => OptimizationError::new_err(msg),
    }
}

fn input(msg: impl Into<String>) -> PyErr {
    InputError::new_err(msg.into())
}

/// A float64 array from any array-like: its shape and its values in C order.
fn floats(obj: &Bound<'_, PyAny>) -> PyResult<(Vec<usize>, Vec<f64>)> {
    let np = obj.py().import("numpy")?;
    let arr = np.call_method1("ascontiguousarray", (obj, "float64"))?;
    let arr = arr.downcast::<PyArrayDyn<f64>>()?;
    let ro = arr.readonly();
    Ok((ro.shape().to_vec(), ro.as_array().iter().copied().collect()))
}

/// `n` rows of `width` values (a single row is accepted as `(width,)`).
fn rows(obj: &Bound<'_, PyAny>, width: usize, what: &str) -> PyResult<Vec<Vec<f64>>> {
    let (shape, v) = floats(obj)?;
    let ok = match shape.as_slice() {
        [w] => *w == width,
        [_, w] => *w == width,
        _ => false,
    };
    if !ok {
        return Err(input(format!(
            "{what}: expected an array of shape (n, {width}), found shape {shape:?}"
        )));
    }
    Ok(v.chunks(width).map(<[f64]>::to_vec).collect())
}

/// A square `n × n` matrix.
fn square<const N: usize>(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<SMatrix<f64, N, N>> {
    let (shape, v) = floats(obj)?;
    if shape != [N, N] {
        return Err(input(format!(
            "{what}: expected a {N}×{N} matrix, found shape {shape:?}"
        )));
    }
    let m = SMatrix::<f64, N, N>::from_row_slice(&v);
    if (m - m.transpose()).abs().max() > 1e-12 * m.abs().max().max(1.0) {
        return Err(input(format!(
            "{what}: the information matrix is not symmetric"
        )));
    }
    Ok(m)
}

/// A pose from a 4×4 matrix or `(x, y, z, qx, qy, qz, qw)`.
fn pose3(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<SE3> {
    let (shape, v) = floats(obj)?;
    match shape.as_slice() {
        [7] => {
            let q = nalgebra::Quaternion::new(v[6], v[3], v[4], v[5]);
            if q.norm() == 0.0 {
                return Err(input(format!("{what}: the quaternion is zero")));
            }
            Ok(SE3::new(
                Vector3::new(v[0], v[1], v[2]),
                UnitQuaternion::from_quaternion(q),
            ))
        }
        [4, 4] => {
            let m = Matrix4::from_row_slice(&v);
            let r = m.fixed_view::<3, 3>(0, 0).into_owned();
            if (r.transpose() * r - nalgebra::Matrix3::identity())
                .abs()
                .max()
                > 1e-6
            {
                return Err(input(format!(
                    "{what}: the rotation block is not orthonormal"
                )));
            }
            let rot = nalgebra::Rotation3::from_matrix_unchecked(r);
            Ok(SE3(Isometry3::from_parts(
                Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
                UnitQuaternion::from_rotation_matrix(&rot),
            )))
        }
        _ => Err(input(format!(
            "{what}: expected a 4×4 matrix or (x, y, z, qx, qy, qz, qw), found shape {shape:?}"
        ))),
    }
}

fn tq(p: &SE3) -> [f64; 7] {
    let t = p.translation();
    let q = p.rotation();
    [t.x, t.y, t.z, q.i, q.j, q.k, q.w]
}

fn matrix4(p: &SE3) -> Matrix4<f64> {
    p.0.to_homogeneous()
}

fn vec_n<const N: usize>(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<[f64; N]> {
    let (shape, v) = floats(obj)?;
    if shape != [N] {
        return Err(input(format!(
            "{what}: expected {N} values, found shape {shape:?}"
        )));
    }
    let mut out = [0.0; N];
    out.copy_from_slice(&v);
    Ok(out)
}

/// The vertex kinds: name, tangent dimension, estimate width.
const VERTEX_KINDS: [(&str, &str); 7] = [
    ("se2", "SE2 pose (x, y, θ): (n, 3)"),
    ("xy", "2D point: (n, 2)"),
    ("se3", "SE3 pose (VERTEX_SE3:QUAT): (n, 4, 4) matrices"),
    ("se3_tq", "the same SE3 poses as (n, 7): x y z qx qy qz qw"),
    ("xyz", "3D point: (n, 3)"),
    (
        "se3_expmap",
        "SE3 pose of g2o's sba types (VERTEX_SE3:EXPMAP, world to camera): (n, 4, 4)",
    ),
    (
        "camera",
        "BAL camera: (n, 9) rotation vector, translation, f, k1, k2",
    ),
];

fn kinds_message() -> String {
    VERTEX_KINDS
        .iter()
        .map(|(k, _)| *k)
        .collect::<Vec<_>>()
        .join(", ")
}

/// A summary of one optimization run.
#[pyclass(module = "graphopt", frozen, get_all)]
pub struct Summary {
    /// chi2 `Σ eᵀ Ω e` at the initial estimate (no ½, as g2o reports it).
    initial_chi2: f64,
    /// chi2 at the final estimate.
    final_chi2: f64,
    /// The objective with robust kernels (equal to chi2 without).
    initial_robust_chi2: f64,
    /// The robust objective at the final estimate.
    final_robust_chi2: f64,
    /// Iterations run.
    iterations: usize,
    /// Why it stopped: max_iterations, converged, small_gradient, small_step, no_decrease,
    /// numerical_failure.
    stop_reason: String,
    /// Optimization wall time in seconds (reading excluded).
    seconds: f64,
    /// Algorithm name.
    algorithm: String,
    /// Linear solver name.
    solver: String,
    /// What the linear solver chose.
    solver_details: String,
    /// Scalar unknowns.
    unknowns: usize,
    /// The id fixed to remove the gauge freedom, if any.
    gauge_fixed: Option<i64>,
    /// Which estimate the iterations started from: file, global or spanning-tree.
    start: String,
    /// chi2 of the file's estimate, and of the start (`initial_chi2` equals `start_chi2`).
    file_chi2: f64,
    /// chi2 the iterations started from.
    start_chi2: f64,
    /// Seconds spent choosing the start (included in `seconds`).
    start_seconds: f64,
    /// Vertices set by the initial guess (0 when starting from the file).
    guess_vertices: usize,
    /// Edges that got the robust kernel.
    robust_edges: usize,
    /// One dict per iteration: iteration, chi2, lambda, seconds, accepted, trials.
    per_iteration: Vec<Py<PyDict>>,
    /// Seconds per phase: analyze, linearize, factor, solve.
    phase_seconds: Py<PyDict>,
    /// With `gnc`: the ids of the vertices of each rejected edge (weight < 0.5); else empty.
    rejected_edges: Vec<Vec<i64>>,
}

#[pymethods]
impl Summary {
    fn __repr__(&self) -> String {
        format!(
            "Summary(stop_reason='{}', iterations={}, initial_chi2={}, final_chi2={}, seconds={:.4})",
            self.stop_reason, self.iterations, self.initial_chi2, self.final_chi2, self.seconds
        )
    }
}

fn summary(py: Python<'_>, o: &graphopt_problem::Outcome, p: &Inner) -> PyResult<Summary> {
    let s: &InnerSummary = &o.summary;
    let per_iteration = s
        .per_iteration
        .iter()
        .map(|it| {
            let d = PyDict::new(py);
            d.set_item("iteration", it.iteration)?;
            d.set_item("chi2", it.chi2)?;
            d.set_item("lambda", it.lambda)?;
            d.set_item("seconds", it.seconds)?;
            d.set_item("accepted", it.accepted)?;
            d.set_item("trials", it.trials)?;
            Ok(d.unbind())
        })
        .collect::<PyResult<Vec<_>>>()?;
    let phases = PyDict::new(py);
    phases.set_item("analyze", s.times.analyze)?;
    phases.set_item("linearize", s.times.linearize)?;
    phases.set_item("factor", s.times.factor)?;
    phases.set_item("solve", s.times.solve)?;
    Ok(Summary {
        initial_chi2: s.initial_chi2,
        final_chi2: s.final_chi2,
        initial_robust_chi2: s.initial_robust_chi2,
        final_robust_chi2: s.final_robust_chi2,
        iterations: s.iterations,
        stop_reason: s.stop_reason.as_str().to_string(),
        seconds: s.seconds,
        algorithm: s.algorithm.clone(),
        solver: s.solver.clone(),
        solver_details: s.solver_details.clone(),
        unknowns: s.unknowns,
        gauge_fixed: o.gauge_fixed,
        start: o
            .start
            .as_ref()
            .map_or("file", |r| r.start.as_str())
            .to_string(),
        file_chi2: o.start.as_ref().map_or(s.initial_chi2, |r| r.file_chi2),
        start_chi2: o.start.as_ref().map_or(s.initial_chi2, |r| r.start_chi2),
        start_seconds: o.start.as_ref().map_or(0.0, |r| r.seconds),
        guess_vertices: o.start.as_ref().map_or(0, |r| r.vertices_set),
        robust_edges: o.robust_edges,
        per_iteration,
        phase_seconds: phases.unbind(),
        rejected_edges: o
            .gnc
            .as_ref()
            .map_or_else(Vec::new, |g| p.edge_file_ids(&g.rejected())),
    })
}

/// A graph (or BAL problem) with its ids: read from a file with `graphopt.read`, or built with
/// `add_vertex` / `add_edge`; optimized in place.
#[pyclass(module = "graphopt")]
pub struct Problem {
    inner: Inner,
}

fn parse_enum<T: std::str::FromStr<Err = String>>(s: &str) -> PyResult<T> {
    s.parse::<T>().map_err(PyValueError::new_err)
}

impl Problem {
    fn g2o(&mut self) -> PyResult<&mut G2oGraph> {
        match self.inner.model_mut() {
            Model::Graph(g) => Ok(g),
            Model::Bal(_) => Err(input(
                "a BAL problem cannot get new vertices or edges: build a graph with graphopt.Problem()",
            )),
        }
    }

    fn handle<V: Vertex>(&mut self, id: i64, what: &str) -> PyResult<VertexId<V>> {
        let any = self
            .inner
            .vertex_of(id)
            .ok_or_else(|| PyKeyError::new_err(format!("{what}: no vertex with id {id}")))?;
        self.inner.graph().typed::<V>(any).ok_or_else(|| {
            input(format!(
                "{what}: vertex {id} is a {}, not a {}",
                short(self.inner.graph().vertex_type_name(any)),
                short(std::any::type_name::<V>())
            ))
        })
    }

    fn add<Ed: Edge<E, D>, const E: usize, const D: usize>(&mut self, e: Ed) -> PyResult<()> {
        self.g2o()?
            .graph
            .add_edge(e)
            .map(|_| ())
            .map_err(|e| input(e.to_string()))
    }

    fn estimates_of<V: Vertex, const W: usize>(
        &self,
        py: Python<'_>,
        f: impl Fn(&V) -> [f64; W],
    ) -> (Py<PyAny>, Py<PyAny>) {
        let g = self.inner.graph();
        let ids = g.vertex_ids_of::<V>();
        let mut values = Vec::with_capacity(ids.len() * W);
        let mut out_ids = Vec::with_capacity(ids.len());
        for &h in &ids {
            values.extend_from_slice(&f(g.vertex(h)));
            out_ids.push(self.inner.id_of(h.untyped()));
        }
        let a = Array2::from_shape_vec((ids.len(), W), values).expect("shape");
        (
            Array1::from(out_ids).into_pyarray(py).into_any().unbind(),
            a.into_pyarray(py).into_any().unbind(),
        )
    }

    fn poses_of<V: Vertex>(
        &self,
        py: Python<'_>,
        f: impl Fn(&V) -> Matrix4<f64>,
    ) -> (Py<PyAny>, Py<PyAny>) {
        let g = self.inner.graph();
        let ids = g.vertex_ids_of::<V>();
        let mut values = Vec::with_capacity(ids.len() * 16);
        let mut out_ids = Vec::with_capacity(ids.len());
        for &h in &ids {
            let m = f(g.vertex(h));
            for r in 0..4 {
                for c in 0..4 {
                    values.push(m[(r, c)]);
                }
            }
            out_ids.push(self.inner.id_of(h.untyped()));
        }
        let a = Array3::from_shape_vec((ids.len(), 4, 4), values).expect("shape");
        (
            Array1::from(out_ids).into_pyarray(py).into_any().unbind(),
            a.into_pyarray(py).into_any().unbind(),
        )
    }

    /// The handles of `kind` in the order `estimates(kind)` lists them, or those of `ids`.
    fn targets<V: Vertex>(
        &mut self,
        ids: Option<Vec<i64>>,
        n: usize,
    ) -> PyResult<Vec<VertexId<V>>> {
        let hs = match ids {
            None => self.inner.graph().vertex_ids_of::<V>(),
            Some(ids) => ids
                .iter()
                .map(|&id| self.handle::<V>(id, "set_estimates"))
                .collect::<PyResult<Vec<_>>>()?,
        };
        if hs.len() != n {
            return Err(input(format!(
                "set_estimates: {n} rows for {} vertices",
                hs.len()
            )));
        }
        Ok(hs)
    }

    fn set_rows<V: Vertex, const W: usize>(
        &mut self,
        values: &Bound<'_, PyAny>,
        ids: Option<Vec<i64>>,
        f: impl Fn(&[f64]) -> V,
    ) -> PyResult<()> {
        let rows = rows(values, W, "set_estimates")?;
        let hs = self.targets::<V>(ids, rows.len())?;
        let g = self.inner.graph_mut();
        for (h, r) in hs.into_iter().zip(rows) {
            *g.vertex_mut(h) = f(&r);
        }
        Ok(())
    }

    fn set_poses<V: Vertex>(
        &mut self,
        values: &Bound<'_, PyAny>,
        ids: Option<Vec<i64>>,
        f: impl Fn(SE3) -> V,
    ) -> PyResult<()> {
        let (shape, v) = floats(values)?;
        let n = match shape.as_slice() {
            [n, 4, 4] => *n,
            [4, 4] => 1,
            _ => {
                return Err(input(format!(
                    "set_estimates: expected an array of shape (n, 4, 4), found shape {shape:?}"
                )))
            }
        };
        let py = values.py();
        let mut poses = Vec::with_capacity(n);
        for k in 0..n {
            let m = numpy::ndarray::Array2::from_shape_vec((4, 4), v[k * 16..k * 16 + 16].to_vec())
                .expect("shape");
            let arr = m.into_pyarray(py);
            poses.push(pose3(arr.as_any(), "set_estimates")?);
        }
        let hs = self.targets::<V>(ids, n)?;
        let g = self.inner.graph_mut();
        for (h, p) in hs.into_iter().zip(poses) {
            *g.vertex_mut(h) = f(p);
        }
        Ok(())
    }
}

fn short(name: &str) -> &str {
    name.rsplit("::").next().unwrap_or(name)
}

#[pymethods]
impl Problem {
    /// An empty graph, to be built with `add_vertex` and `add_edge` (written as g2o).
    #[new]
    fn new() -> Self {
        Self {
            inner: Inner::from_graph(G2oGraph::new(), "<python>"),
        }
    }

    /// The format it was read in and is written in: "g2o", "toro" or "bal".
    #[getter]
    fn format(&self) -> &'static str {
        self.inner.format().as_str()
    }

    /// Writes in another format from now on ("g2o" or "toro" for graphs).
    #[setter(format)]
    fn set_format(&mut self, py: Python<'_>, format: &str) -> PyResult<()> {
        let f: Format = parse_enum(format)?;
        self.inner.set_format(f).map_err(|e| to_py(py, e))
    }

    /// The path it was read from.
    #[getter]
    fn name(&self) -> String {
        self.inner.name().to_string()
    }

    /// Number of vertices.
    #[getter]
    fn num_vertices(&self) -> usize {
        self.inner.graph().num_vertices()
    }

    /// Number of edges.
    #[getter]
    fn num_edges(&self) -> usize {
        self.inner.graph().num_edges()
    }

    /// chi2 `Σ eᵀ Ω e` at the current estimate (robust cost with kernels set).
    fn chi2(&self) -> f64 {
        self.inner.graph().chi2()
    }

    /// Vertex and edge counts by type, and whether the graph is anchored.
    fn describe(&self, py: Python<'_>) -> PyResult<Py<PyDict>> {
        let d = self.inner.describe();
        let out = PyDict::new(py);
        let counts = |c: &[(&str, usize)]| -> PyResult<Py<PyDict>> {
            let m = PyDict::new(py);
            for (t, n) in c {
                m.set_item(short(t), n)?;
            }
            Ok(m.unbind())
        };
        out.set_item("format", d.format.as_str())?;
        out.set_item("vertices", counts(&d.vertex_counts)?)?;
        out.set_item("edges", counts(&d.edge_counts)?)?;
        out.set_item("components", d.components)?;
        out.set_item("fixed", d.fixed)?;
        out.set_item("anchored", d.anchored)?;
        out.set_item("default_gauge", d.default_gauge.as_str())?;
        out.set_item(
            "default_solver",
            format!("{:?}", d.default_solver).to_lowercase(),
        )?;
        out.set_item("chi2", d.chi2)?;
        Ok(out.unbind())
    }

    /// Optimizes in place with the command line's defaults and policy (gauge, Schur complement
    /// for bundle adjustment, …); returns a `Summary`. Releases the GIL while it runs.
    #[pyo3(signature = (
        algorithm = "lm", max_iterations = 100, robust = None, robust_non_sequential = false,
        guess = "auto", solver = None, precision = "mixed", gauge = None,
        relative_tolerance = None, gradient_tolerance = None, parameter_tolerance = None,
        lm_schedule = None, fix = None, gnc = None
    ))]
    #[allow(clippy::too_many_arguments)]
    fn optimize(
        &mut self,
        py: Python<'_>,
        algorithm: &str,
        max_iterations: usize,
        robust: Option<&str>,
        robust_non_sequential: bool,
        guess: Option<&str>,
        solver: Option<&str>,
        precision: &str,
        gauge: Option<&str>,
        relative_tolerance: Option<f64>,
        gradient_tolerance: Option<f64>,
        parameter_tolerance: Option<f64>,
        lm_schedule: Option<&str>,
        fix: Option<Vec<i64>>,
        gnc: Option<&str>,
    ) -> PyResult<Summary> {
        let defaults = Settings::default();
        let settings = Settings {
            algorithm: parse_enum::<AlgorithmKind>(algorithm)?,
            solver: solver.map(parse_enum::<SolverKind>).transpose()?,
            precision: parse_enum::<SolverPrecision>(precision)?,
            lm_schedule: match lm_schedule {
                Some(l) => parse_enum::<graphopt_problem::LmSchedule>(l)?,
                None => defaults.lm_schedule,
            },
            max_iterations,
            relative_tolerance: relative_tolerance.unwrap_or(defaults.relative_tolerance),
            gradient_tolerance: gradient_tolerance.unwrap_or(defaults.gradient_tolerance),
            step_tolerance: parameter_tolerance.unwrap_or(defaults.step_tolerance),
            predicted_stop: defaults.predicted_stop,
            gauge: gauge.map(parse_enum::<Gauge>).transpose()?,
            guess: match guess {
                None => Guess::None,
                Some(g) => parse_enum::<Guess>(g)?,
            },
            robust: robust
                .map(|spec| {
                    graphopt_problem::parse_kernel(spec).map(|kernel| Robust {
                        kernel,
                        non_sequential: robust_non_sequential,
                    })
                })
                .transpose()
                .map_err(PyValueError::new_err)?,
            gnc: gnc
                .map(|loss| {
                    parse_enum::<graphopt_problem::GncLoss>(loss).map(|loss| {
                        graphopt_problem::GncOptions {
                            loss,
                            ..Default::default()
                        }
                    })
                })
                .transpose()?,
        };
        if let Some(ids) = fix {
            self.inner.fix(&ids, "fix").map_err(|e| to_py(py, e))?;
        }
        let inner = &mut self.inner;
        let outcome = py
            .allow_threads(|| inner.optimize(&settings, |_| {}))
            .map_err(|e| to_py(py, e))?;
        summary(py, &outcome, &self.inner)
    }

    /// Writes the problem in its format (atomically: a failed write leaves an existing file
    /// intact). Returns the number of edges the format cannot hold (not written).
    fn write(&self, py: Python<'_>, path: PathBuf) -> PyResult<usize> {
        self.inner.write(&path).map_err(|e| to_py(py, e))
    }

    /// The text `write` would write.
    fn to_text(&self, py: Python<'_>) -> PyResult<String> {
        self.inner
            .to_text()
            .map(|w| w.text)
            .map_err(|e| to_py(py, e))
    }

    /// `(ids, values)` of the vertices of one kind, in insertion order. Kinds: se2 (n, 3) x y θ;
    /// xy (n, 2); se3 (n, 4, 4); se3_tq (n, 7) x y z qx qy qz qw; xyz (n, 3); se3_expmap
    /// (n, 4, 4); camera (n, 9) BAL rotation vector, translation, f, k1, k2. Ids are file ids
    /// (BAL: camera and point indices).
    fn estimates(&self, py: Python<'_>, kind: &str) -> PyResult<(Py<PyAny>, Py<PyAny>)> {
        Ok(match kind {
            "se2" => self.estimates_of::<VertexSE2, 3>(py, |v| v.0.to_vector().into()),
            "xy" => self.estimates_of::<VertexPointXY, 2>(py, |v| v.0.into()),
            "xyz" => self.estimates_of::<VertexPointXYZ, 3>(py, |v| v.0.into()),
            "se3_tq" => self.estimates_of::<VertexSE3, 7>(py, |v| tq(&v.0)),
            "camera" => self.estimates_of::<VertexBalCamera, 9>(py, |v| v.params()),
            "se3" => self.poses_of::<VertexSE3>(py, |v| matrix4(&v.0)),
            "se3_expmap" => self.poses_of::<VertexSE3Expmap>(py, |v| matrix4(&v.0)),
            other => {
                return Err(PyValueError::new_err(format!(
                    "unknown vertex kind '{other}': expected one of {}",
                    kinds_message()
                )))
            }
        })
    }

    /// Sets the estimates of the vertices of one kind from an array shaped as `estimates`
    /// returns it; `ids` picks the vertices (default: all of that kind, in `estimates` order).
    #[pyo3(signature = (kind, values, ids = None))]
    fn set_estimates(
        &mut self,
        kind: &str,
        values: &Bound<'_, PyAny>,
        ids: Option<Vec<i64>>,
    ) -> PyResult<()> {
        match kind {
            "se2" => {
                self.set_rows::<VertexSE2, 3>(values, ids, |r| VertexSE2::new(r[0], r[1], r[2]))
            }
            "xy" => {
                self.set_rows::<VertexPointXY, 2>(values, ids, |r| VertexPointXY::new(r[0], r[1]))
            }
            "xyz" => self.set_rows::<VertexPointXYZ, 3>(values, ids, |r| {
                VertexPointXYZ::new(r[0], r[1], r[2])
            }),
            "se3_tq" => {
                let rows = rows(values, 7, "set_estimates")?;
                let py = values.py();
                let poses = rows
                    .iter()
                    .map(|r| {
                        let a = Array1::from(r.clone()).into_pyarray(py);
                        pose3(a.as_any(), "set_estimates")
                    })
                    .collect::<PyResult<Vec<_>>>()?;
                let hs = self.targets::<VertexSE3>(ids, poses.len())?;
                let g = self.inner.graph_mut();
                for (h, p) in hs.into_iter().zip(poses) {
                    *g.vertex_mut(h) = VertexSE3(p);
                }
                Ok(())
            }
            "camera" => self.set_rows::<VertexBalCamera, 9>(values, ids, |r| {
                let mut p = [0.0; 9];
                p.copy_from_slice(r);
                VertexBalCamera::from_params(&p)
            }),
            "se3" => self.set_poses::<VertexSE3>(values, ids, |p| VertexSE3(p)),
            "se3_expmap" => self.set_poses::<VertexSE3Expmap>(values, ids, VertexSE3Expmap),
            other => Err(PyValueError::new_err(format!(
                "unknown vertex kind '{other}': expected one of {}",
                kinds_message()
            ))),
        }
    }

    /// Adds a vertex with a new id. `estimate` as one row of `estimates(kind)` (se3 and
    /// se3_expmap: a 4×4 matrix or x y z qx qy qz qw).
    #[pyo3(signature = (kind, id, estimate, fixed = false))]
    fn add_vertex(
        &mut self,
        kind: &str,
        id: i64,
        estimate: &Bound<'_, PyAny>,
        fixed: bool,
    ) -> PyResult<()> {
        if self.inner.vertex_of(id).is_some() {
            return Err(input(format!("add_vertex: vertex {id} already exists")));
        }
        let g = self.g2o()?;
        let v = match kind {
            "se2" => {
                let [x, y, t] = vec_n::<3>(estimate, "se2 estimate")?;
                g.add_vertex(id, VertexSE2::new(x, y, t)).untyped()
            }
            "xy" => {
                let [x, y] = vec_n::<2>(estimate, "xy estimate")?;
                g.add_vertex(id, VertexPointXY::new(x, y)).untyped()
            }
            "xyz" => {
                let [x, y, z] = vec_n::<3>(estimate, "xyz estimate")?;
                g.add_vertex(id, VertexPointXYZ::new(x, y, z)).untyped()
            }
            "se3" | "se3_tq" => g
                .add_vertex(id, VertexSE3(pose3(estimate, "se3 estimate")?))
                .untyped(),
            "se3_expmap" => g
                .add_vertex(id, VertexSE3Expmap(pose3(estimate, "se3_expmap estimate")?))
                .untyped(),
            "camera" => {
                let p = vec_n::<9>(estimate, "camera estimate")?;
                g.add_vertex(id, VertexBalCamera::from_params(&p)).untyped()
            }
            other => {
                return Err(PyValueError::new_err(format!(
                    "unknown vertex kind '{other}': expected one of {}",
                    kinds_message()
                )))
            }
        };
        g.graph.set_fixed(v, fixed);
        Ok(())
    }

    /// Holds vertices fixed (or frees them with `fixed=False`).
    #[pyo3(signature = (ids, fixed = true))]
    fn fix(&mut self, py: Python<'_>, ids: Vec<i64>, fixed: bool) -> PyResult<()> {
        if fixed {
            return self.inner.fix(&ids, "fix").map_err(|e| to_py(py, e));
        }
        for id in ids {
            let v = self
                .inner
                .vertex_of(id)
                .ok_or_else(|| PyKeyError::new_err(format!("fix: no vertex with id {id}")))?;
            self.inner.graph_mut().set_fixed(v, false);
        }
        Ok(())
    }

    /// Whether a vertex is fixed.
    fn is_fixed(&self, id: i64) -> PyResult<bool> {
        let v = self
            .inner
            .vertex_of(id)
            .ok_or_else(|| PyKeyError::new_err(format!("no vertex with id {id}")))?;
        Ok(self.inner.graph().is_fixed(v))
    }

    /// Adds an edge between vertices (by id) with a measurement and an information matrix.
    /// Kinds (vertices; measurement; information):
    /// se2 (se2, se2; x y θ; 3×3), se2_xy (se2, xy; x y; 2×2), se2_prior (se2; x y θ; 3×3),
    /// se3 (se3, se3; 4×4 or x y z qx qy qz qw; 6×6), se3_prior (se3; pose; 6×6),
    /// se3_xyz (se3, xyz; x y z; 3×3), xyz (xyz, xyz; x y z; 3×3),
    /// se3_expmap (se3_expmap, se3_expmap; pose; 6×6),
    /// project_uv (xyz, se3_expmap; u v; 2×2; camera=(f, cx, cy, baseline)),
    /// project_uvu (xyz, se3_expmap; u v u_right; 3×3; camera=...),
    /// bal (camera, xyz; u v; information ignored: BAL's is the identity).
    #[pyo3(signature = (kind, ids, measurement, information = None, camera = None))]
    fn add_edge(
        &mut self,
        kind: &str,
        ids: Vec<i64>,
        measurement: &Bound<'_, PyAny>,
        information: Option<&Bound<'_, PyAny>>,
        camera: Option<(f64, f64, f64, f64)>,
    ) -> PyResult<()> {
        let arity = match kind {
            "se2_prior" | "se3_prior" => 1,
            _ => 2,
        };
        if ids.len() != arity {
            return Err(input(format!(
                "add_edge '{kind}': expected {arity} vertex ids, found {}",
                ids.len()
            )));
        }
        let info = |n: usize| -> PyResult<&Bound<'_, PyAny>> {
            information.ok_or_else(|| {
                input(format!(
                    "add_edge '{kind}': an {n}×{n} information matrix is needed"
                ))
            })
        };
        let w = format!("add_edge '{kind}'");
        match kind {
            "se2" => {
                let (a, b) = (self.handle(ids[0], &w)?, self.handle(ids[1], &w)?);
                let [x, y, t] = vec_n::<3>(measurement, &w)?;
                let e = EdgeSE2::new(a, b, SE2::new(x, y, t), square::<3>(info(3)?, &w)?);
                self.add(e)
            }
            "se2_xy" => {
                let (a, b) = (self.handle(ids[0], &w)?, self.handle(ids[1], &w)?);
                let [x, y] = vec_n::<2>(measurement, &w)?;
                let e = EdgeSE2PointXY::new(a, b, Vector2::new(x, y), square::<2>(info(2)?, &w)?);
                self.add(e)
            }
            "se2_prior" => {
                let a = self.handle(ids[0], &w)?;
                let [x, y, t] = vec_n::<3>(measurement, &w)?;
                let e = EdgeSE2Prior::new(a, SE2::new(x, y, t), square::<3>(info(3)?, &w)?);
                self.add(e)
            }
            "se3" => {
                let (a, b) = (self.handle(ids[0], &w)?, self.handle(ids[1], &w)?);
                let e = EdgeSE3::new(a, b, pose3(measurement, &w)?, square::<6>(info(6)?, &w)?);
                self.add(e)
            }
            "se3_prior" => {
                let a = self.handle(ids[0], &w)?;
                let z = pose3(measurement, &w)?;
                let m = square::<6>(info(6)?, &w)?;
                let g = self.g2o()?;
                let offset_id = identity_offset(g);
                self.add(EdgeSE3Prior::new(
                    a,
                    z,
                    m,
                    offset_id,
                    SE3::<f64>::identity(),
                ))
            }
            "se3_xyz" => {
                let (a, b) = (self.handle(ids[0], &w)?, self.handle(ids[1], &w)?);
                let [x, y, z] = vec_n::<3>(measurement, &w)?;
                let m = square::<3>(info(3)?, &w)?;
                let g = self.g2o()?;
                let offset_id = identity_offset(g);
                self.add(EdgeSE3PointXYZ::new(
                    a,
                    b,
                    Vector3::new(x, y, z),
                    m,
                    offset_id,
                    SE3::<f64>::identity(),
                ))
            }
            "xyz" => {
                let (a, b) = (self.handle(ids[0], &w)?, self.handle(ids[1], &w)?);
                let [x, y, z] = vec_n::<3>(measurement, &w)?;
                let e = EdgePointXYZ::new(a, b, Vector3::new(x, y, z), square::<3>(info(3)?, &w)?);
                self.add(e)
            }
            "se3_expmap" => {
                let (a, b) = (self.handle(ids[0], &w)?, self.handle(ids[1], &w)?);
                let e =
                    EdgeSE3Expmap::new(a, b, pose3(measurement, &w)?, square::<6>(info(6)?, &w)?);
                self.add(e)
            }
            "project_uv" | "project_uvu" => {
                let (p, c) = (self.handle(ids[0], &w)?, self.handle(ids[1], &w)?);
                let (f, cx, cy, baseline) = camera
                    .ok_or_else(|| input(format!("{w}: camera=(f, cx, cy, baseline) is needed")))?;
                let params = CameraParameters::new(f, cx, cy, baseline);
                let g = self.g2o()?;
                let camera_id = camera_id(g, &params);
                if kind == "project_uv" {
                    let [u, v] = vec_n::<2>(measurement, &w)?;
                    let m = square::<2>(info(2)?, &w)?;
                    self.add(EdgeProjectXYZ2UV::new(
                        p,
                        c,
                        Vector2::new(u, v),
                        m,
                        camera_id,
                        params,
                    ))
                } else {
                    let [u, v, r] = vec_n::<3>(measurement, &w)?;
                    let m = square::<3>(info(3)?, &w)?;
                    self.add(EdgeProjectXYZ2UVU::new(
                        p,
                        c,
                        Vector3::new(u, v, r),
                        m,
                        camera_id,
                        params,
                    ))
                }
            }
            "bal" => {
                let (c, p) = (self.handle(ids[0], &w)?, self.handle(ids[1], &w)?);
                let [u, v] = vec_n::<2>(measurement, &w)?;
                self.add(EdgeBalProjection::new(c, p, Vector2::new(u, v)))
            }
            other => Err(PyValueError::new_err(format!(
                "unknown edge kind '{other}': expected se2, se2_xy, se2_prior, se3, se3_prior, \
                 se3_xyz, xyz, se3_expmap, project_uv, project_uvu or bal"
            ))),
        }
    }

    /// Marginal covariances at the current estimate, `{id: (d, d) array}` in each vertex's
    /// tangent (oplus) coordinates, from the same normal equations as the optimization.
    fn marginals(&mut self, py: Python<'_>, ids: Vec<i64>) -> PyResult<Py<PyDict>> {
        let blocks = self.inner.marginals(&ids).map_err(|e| to_py(py, e))?;
        let out = PyDict::new(py);
        for (id, m) in ids.iter().zip(blocks) {
            let a = Array2::from_shape_fn((m.nrows(), m.ncols()), |(r, c)| m[(r, c)]);
            out.set_item(id, a.into_pyarray(py))?;
        }
        Ok(out.unbind())
    }

    fn __repr__(&self) -> String {
        format!(
            "Problem('{}', format='{}', vertices={}, edges={})",
            self.inner.name(),
            self.inner.format(),
            self.inner.graph().num_vertices(),
            self.inner.graph().num_edges()
        )
    }
}

/// The parameter id of an identity `PARAMS_SE3OFFSET` (defined on first use), so that priors
/// and landmark edges built from Python write readable g2o files.
fn identity_offset(g: &mut G2oGraph) -> i64 {
    let identity = SE3::<f64>::identity().to_vector_qt().to_vec();
    if let Some((&id, _)) = g
        .context
        .params
        .iter()
        .find(|(_, (tag, v))| tag == graphopt_types::slam3d::SE3_OFFSET_TAG && *v == identity)
    {
        return id;
    }
    let id = g.context.params.keys().next_back().map_or(0, |k| k + 1);
    set_se3_offset(g, id, &SE3::<f64>::identity());
    id
}

/// The parameter id of a camera (defined on first use).
fn camera_id(g: &mut G2oGraph, c: &CameraParameters) -> i64 {
    let values = vec![c.fx, c.cx, c.cy, c.baseline];
    if let Some((&id, _)) = g
        .context
        .params
        .iter()
        .find(|(_, (tag, v))| tag == graphopt_types::sba::CAMERA_PARAMETERS_TAG && *v == values)
    {
        return id;
    }
    let id = g.context.params.keys().next_back().map_or(0, |k| k + 1);
    let _ = set_camera_parameters(g, id, c);
    id
}

/// Reads a file in any supported format (g2o, TORO, BAL; detected by content, plain or
/// gzip-compressed). Raises `graphopt.ParseError` (with file, line, column, token) on bad
/// input and `OSError` when the file cannot be read.
#[pyfunction]
#[pyo3(signature = (path, format = None, create_missing_vertices = false, repair_information = false))]
fn read(
    py: Python<'_>,
    path: PathBuf,
    format: Option<&str>,
    create_missing_vertices: bool,
    repair_information: bool,
) -> PyResult<Problem> {
    let options = graphopt_problem::ReadOptions {
        format: format.map(parse_enum::<Format>).transpose()?,
        create_missing_vertices,
        repair_information,
    };
    let inner = py
        .allow_threads(|| Inner::read_with(&path, &options, &mut |_, _| {}))
        .map_err(|e| to_py(py, e))?;
    Ok(Problem { inner })
}

/// Parses text in any supported format (detected when `format` is None).
#[pyfunction]
#[pyo3(signature = (text, format = None, name = "<text>"))]
fn parse(py: Python<'_>, text: &str, format: Option<&str>, name: &str) -> PyResult<Problem> {
    let f = format.map(parse_enum::<Format>).transpose()?;
    let inner = Inner::parse(text.as_bytes(), f, name).map_err(|e| to_py(py, e))?;
    Ok(Problem { inner })
}

/// A simulated world with noisy measurements, the one `graphopt simulate` writes: "2d" (a
/// Manhattan-style trajectory with loop closures), "sphere" or "grid" (3D pose graphs).
#[pyfunction]
#[pyo3(signature = (world = "sphere", seed = 0))]
fn simulate(world: &str, seed: u64) -> PyResult<Problem> {
    use graphopt_types::sim::{world2d, world3d};
    let (graph, name) = match world {
        "2d" => (
            world2d::World2d::simulate(&world2d::World2dConfig::default(), seed).graph,
            "simulated-2d",
        ),
        "sphere" => (
            world3d::sphere(&world3d::Sphere3dConfig::default(), seed).graph,
            "simulated-sphere",
        ),
        "grid" => (
            world3d::grid(&world3d::Grid3dConfig::default(), seed).graph,
            "simulated-grid",
        ),
        other => {
            return Err(PyValueError::new_err(format!(
                "unknown world '{other}': expected 2d, sphere or grid"
            )))
        }
    };
    Ok(Problem {
        inner: Inner::from_graph(graph, name),
    })
}

/// The graphopt extension module.
#[pymodule]
fn _graphopt(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_function(wrap_pyfunction!(read, m)?)?;
    m.add_function(wrap_pyfunction!(parse, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_class::<Problem>()?;
    m.add_class::<Summary>()?;
    m.add("GraphoptError", py.get_type::<GraphoptError>())?;
    m.add("ParseError", py.get_type::<ParseError>())?;
    m.add("OptimizationError", py.get_type::<OptimizationError>())?;
    m.add("InputError", py.get_type::<InputError>())?;
    Ok(())
}
