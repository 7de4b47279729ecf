//! BAL ("Bundle Adjustment in the Large", Agarwal et al. 2010) problem files.
//!
//! ```text
//! num_cameras num_points num_observations
//! cam_idx pt_idx x y                      (num_observations lines)
//! r1 r2 r3 t1 t2 t3 f k1 k2               (9 values per camera)
//! X Y Z                                   (3 values per point)
//! ```
//!
//! The reader takes whitespace-separated tokens, wherever the line breaks fall (the published
//! files put one value per line after the observations). It rejects, with the line, column and
//! token: counts that the file is too small to hold (before allocating anything for them),
//! indices out of range, numbers that are not finite, a truncated body and trailing tokens.
//! The camera model is [`VertexBalCamera`] / [`EdgeBalProjection`]; points are
//! [`VertexPointXYZ`] vertices marked for the Schur complement
//! ([`Graph::set_marginalized`]).
//!
//! The writer writes the current estimates in the same layout (one observation per line, one
//! value per line after them) with shortest round-trip numbers, atomically
//! ([`write_atomic`]), so `parse(to_text(p))` reproduces `p` bit for bit.

use std::path::Path;

use graphopt_core::{Graph, VertexId};
use nalgebra::{Vector2, Vector3};

use super::{write_atomic_with, Fields, ParseError, ReadError, WriteError};
use crate::sba::{EdgeBalProjection, VertexBalCamera};
use crate::slam3d::VertexPointXYZ;

/// One observation: camera `camera` sees point `point` at pixel `uv`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BalObservation {
    /// Camera index (position in [`BalProblem::cameras`]).
    pub camera: usize,
    /// Point index (position in [`BalProblem::points`]).
    pub point: usize,
    /// The observed pixel.
    pub uv: Vector2<f64>,
}

/// A bundle-adjustment problem: cameras, points, and one [`EdgeBalProjection`] per observation.
///
/// Cameras and points keep the order of the file (index `i` of [`Self::cameras`] is camera `i`
/// of the file); observations are the graph's `EdgeBalProjection` edges, in insertion order.
/// Every point is marked marginalized. Build one in code with [`Self::new`],
/// [`Self::add_camera`], [`Self::add_point`] and [`Self::add_observation`].
#[derive(Default)]
pub struct BalProblem {
    /// The graph: cameras, points (marginalized) and observations.
    pub graph: Graph,
    /// Camera handles, by camera index.
    pub cameras: Vec<VertexId<VertexBalCamera>>,
    /// Point handles, by point index.
    pub points: Vec<VertexId<VertexPointXYZ>>,
}

/// A token stream over the lines of a file, for error positions.
struct Tokens<'a> {
    lines: std::iter::Enumerate<std::str::Split<'a, char>>,
    fields: Fields<'a>,
}

impl<'a> Tokens<'a> {
    fn new(text: &'a str) -> Self {
        Self {
            lines: text.split('\n').enumerate(),
            fields: Fields::new("", 0),
        }
    }

    fn next_token(&mut self) -> Option<&'a str> {
        loop {
            if let Some(t) = self.fields.next_token() {
                return Some(t);
            }
            let (i, line) = self.lines.next()?;
            self.fields = Fields::new(line, i + 1);
        }
    }

    // What was expected is described by a closure, formatted only on an error: formatting it
    // for every token was half of the reading time.
    fn token(&mut self, what: &dyn Fn() -> String) -> Result<&'a str, ParseError> {
        match self.next_token() {
            Some(t) => Ok(t),
            None => Err(ParseError {
                line: self.fields.line().max(1),
                column: 0,
                token: String::new(),
                expected: format!("{} (the file ends here: is it truncated?)", what()),
            }),
        }
    }

    fn count(&mut self, what: &dyn Fn() -> String) -> Result<(usize, &'a str), ParseError> {
        let expected = || format!("a non-negative integer ({})", what());
        let tok = self.token(&expected)?;
        match tok.parse::<usize>() {
            Ok(n) => Ok((n, tok)),
            Err(_) => Err(self.fields.error_at(tok, expected())),
        }
    }

    fn index(
        &mut self,
        what: &dyn Fn() -> String,
        bound: usize,
        kind: &str,
    ) -> Result<usize, ParseError> {
        let (i, tok) = self.count(what)?;
        if i >= bound {
            return Err(self.fields.error_at(
                tok,
                format!(
                    "{} below {bound} (the header announces {bound} {kind})",
                    what()
                ),
            ));
        }
        Ok(i)
    }

    fn f64(&mut self, what: impl Fn() -> String) -> Result<f64, ParseError> {
        let tok = self.token(&|| format!("a number ({})", what()))?;
        match tok.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            Ok(_) => Err(self
                .fields
                .error_at(tok, format!("a finite number ({})", what()))),
            Err(_) => Err(self.fields.error_at(tok, format!("a number ({})", what()))),
        }
    }
}

/// The text of `bytes`, or an error on the first line that is not UTF-8 or holds a NUL.
fn text_of(bytes: &[u8]) -> Result<&str, ParseError> {
    let binary = |at: usize, what: &str| ParseError {
        line: 1 + bytes[..at].iter().filter(|&&b| b == b'\n').count(),
        column: 0,
        token: String::new(),
        expected: format!("text (this line {what}: is the file binary?)"),
    };
    let text = std::str::from_utf8(bytes).map_err(|e| binary(e.valid_up_to(), "is not UTF-8"))?;
    if let Some(at) = bytes.iter().position(|&b| b == 0) {
        return Err(binary(at, "holds NUL bytes"));
    }
    Ok(text)
}

const CAMERA_PARAMETER_NAMES: [&str; 9] = ["r1", "r2", "r3", "t1", "t2", "t3", "f", "k1", "k2"];

/// Whether `bytes` looks like a BAL file: its first non-empty line (skipping `#` comments) is
/// three non-negative integers. Cheap: reads only up to that line.
pub fn looks_like_bal(bytes: &[u8]) -> bool {
    for raw in bytes.split(|&b| b == b'\n') {
        let Ok(line) = std::str::from_utf8(raw) else {
            return false;
        };
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let toks: Vec<&str> = line.split_whitespace().collect();
        return toks.len() == 3
            && toks
                .iter()
                .all(|t| t.bytes().all(|b| b.is_ascii_digit()) && t.parse::<usize>().is_ok());
    }
    false
}

impl BalProblem {
    /// An empty problem.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a camera; returns its index.
    pub fn add_camera(&mut self, camera: VertexBalCamera) -> usize {
        self.cameras.push(self.graph.add_vertex(camera));
        self.cameras.len() - 1
    }

    /// Adds a point (marked marginalized); returns its index.
    pub fn add_point(&mut self, point: Vector3<f64>) -> usize {
        let id = self.graph.add_vertex(VertexPointXYZ(point));
        self.graph.set_marginalized(id, true);
        self.points.push(id);
        self.points.len() - 1
    }

    /// Adds the observation of point `point` by camera `camera` at pixel `uv`.
    ///
    /// # Panics
    /// If either index is out of range.
    pub fn add_observation(&mut self, camera: usize, point: usize, uv: Vector2<f64>) {
        let edge = EdgeBalProjection::new(self.cameras[camera], self.points[point], uv);
        self.graph
            .add_edge(edge)
            .expect("camera and point handles belong to this graph");
    }

    /// Number of observations.
    pub fn num_observations(&self) -> usize {
        self.graph.edges_of::<EdgeBalProjection, 2, 12>().len()
    }

    /// The current estimate of camera `i`.
    pub fn camera(&self, i: usize) -> &VertexBalCamera {
        self.graph.vertex(self.cameras[i])
    }

    /// The current estimate of point `j`.
    pub fn point(&self, j: usize) -> Vector3<f64> {
        self.graph.vertex(self.points[j]).0
    }

    /// The observations, in order, with camera and point indices; `None` if an edge connects a
    /// vertex that is not in [`Self::cameras`] / [`Self::points`].
    pub fn observations(&self) -> Option<Vec<BalObservation>> {
        let n = self.graph.num_vertices();
        let mut index = vec![usize::MAX; n];
        for (i, c) in self.cameras.iter().enumerate() {
            *index.get_mut(c.index())? = i;
        }
        for (j, p) in self.points.iter().enumerate() {
            *index.get_mut(p.index())? = j;
        }
        let edges = self.graph.edges_of::<EdgeBalProjection, 2, 12>();
        let mut out = Vec::with_capacity(edges.len());
        for e in edges {
            let (c, p) = e.ids;
            let (camera, point) = (*index.get(c.index())?, *index.get(p.index())?);
            if camera >= self.cameras.len()
                || self.cameras[camera] != c
                || point >= self.points.len()
                || self.points[point] != p
            {
                return None;
            }
            out.push(BalObservation {
                camera,
                point,
                uv: e.measurement,
            });
        }
        Some(out)
    }

    /// The sum of squared reprojection errors (unit information): the graph's chi2 restricted to
    /// the observations, with points behind their camera included (`bal` of `chi2_ref.py`).
    pub fn chi2(&self) -> f64 {
        self.chi2_where(|_| true)
    }

    /// The chi2 of the observations whose point is in front of its camera (`Pz < 0`), the
    /// objective gtsam and apex-solver minimise (`bal_front` of `chi2_ref.py`).
    pub fn chi2_front(&self) -> f64 {
        self.chi2_where(|pz| pz < 0.0)
    }

    /// Number of observations whose point is not in front of its camera (`Pz ≥ 0`;
    /// `bal_behind` of `chi2_ref.py`).
    pub fn num_behind(&self) -> usize {
        self.graph
            .edges_of::<EdgeBalProjection, 2, 12>()
            .iter()
            .filter(|e| self.depth(e) >= 0.0)
            .count()
    }

    fn depth(&self, e: &EdgeBalProjection) -> f64 {
        let c = self.graph.vertex(e.ids.0);
        c.to_camera(&self.graph.vertex(e.ids.1).0).z
    }

    fn chi2_where(&self, keep: impl Fn(f64) -> bool) -> f64 {
        self.graph
            .edges_of::<EdgeBalProjection, 2, 12>()
            .iter()
            .filter(|e| keep(self.depth(e)))
            .map(|e| {
                let c = self.graph.vertex(e.ids.0);
                (c.project(&self.graph.vertex(e.ids.1).0) - e.measurement).norm_squared()
            })
            .sum()
    }

    /// Reads a BAL file, plain or gzip-compressed (`problem-*.txt.gz`, detected by content).
    pub fn read(path: &Path) -> Result<Self, ReadError> {
        let bytes = super::read_file(path)?;
        Self::parse_bytes(&bytes).map_err(|error| ReadError::Parse {
            path: path.to_path_buf(),
            error,
        })
    }

    /// Parses BAL text.
    pub fn parse(text: &str) -> Result<Self, ParseError> {
        Self::parse_bytes(text.as_bytes())
    }

    /// Parses BAL bytes (see the module docs for what is rejected).
    pub fn parse_bytes(bytes: &[u8]) -> Result<Self, ParseError> {
        let text = text_of(bytes)?;
        let mut toks = Tokens::new(text);
        let (nc, first) = toks.count(&|| "number of cameras".into())?;
        // Positioned now: the header may span lines.
        let mut header_error = toks.fields.error_at(first, "");
        let (np, _) = toks.count(&|| "number of points".into())?;
        let (no, _) = toks.count(&|| "number of observations".into())?;
        // Every value takes at least one character and one separator: a file of `len` bytes
        // holds at most (len + 1) / 2 tokens. Reject counts it cannot hold before allocating.
        let needed = no
            .checked_mul(4)
            .and_then(|a| nc.checked_mul(9).and_then(|b| a.checked_add(b)))
            .and_then(|a| np.checked_mul(3).and_then(|b| a.checked_add(b)))
            .and_then(|a| a.checked_add(3));
        let room = bytes.len() / 2 + 1;
        if needed.is_none_or(|n| n > room) {
            let needed = needed.map_or_else(|| "more than 2^64".to_string(), |n| n.to_string());
            header_error.expected = format!(
                "counts that fit the file ({nc} cameras, {np} points and {no} observations \
                 need {needed} values; a file of {} bytes holds at most {room})",
                bytes.len()
            );
            return Err(header_error);
        }

        let mut obs = Vec::with_capacity(no);
        for k in 0..no {
            let c = toks.index(
                &|| format!("camera index of observation {k}"),
                nc,
                "cameras",
            )?;
            let p = toks.index(&|| format!("point index of observation {k}"), np, "points")?;
            let x = toks.f64(|| format!("x of observation {k}"))?;
            let y = toks.f64(|| format!("y of observation {k}"))?;
            obs.push((c, p, Vector2::new(x, y)));
        }
        let mut problem = BalProblem::new();
        problem.cameras.reserve(nc);
        for i in 0..nc {
            let mut v = [0.0; 9];
            for (k, slot) in v.iter_mut().enumerate() {
                *slot = toks.f64(|| format!("{} of camera {i}", CAMERA_PARAMETER_NAMES[k]))?;
            }
            problem.add_camera(VertexBalCamera::from_params(&v));
        }
        problem.points.reserve(np);
        for j in 0..np {
            let mut v = [0.0; 3];
            for (k, slot) in v.iter_mut().enumerate() {
                *slot = toks.f64(|| format!("{} of point {j}", ["X", "Y", "Z"][k]))?;
            }
            problem.add_point(Vector3::from(v));
        }
        if let Some(tok) = toks.next_token() {
            return Err(toks.fields.error_at(
                tok,
                format!(
                    "the end of the file (the header announces {nc} cameras, {np} points and \
                     {no} observations, all read)"
                ),
            ));
        }
        for (c, p, uv) in obs {
            problem.add_observation(c, p, uv);
        }
        Ok(problem)
    }

    /// The BAL text of the current estimates. `None` if an observation edge connects a vertex
    /// that is not in [`Self::cameras`] / [`Self::points`]. Edges of other types are not
    /// written.
    pub fn to_text(&self) -> Option<String> {
        let obs = self.observations()?;
        let mut out = Vec::with_capacity(40 * obs.len() + 25 * (9 * self.cameras.len()));
        self.write_observations(&obs, &mut out).ok()?;
        String::from_utf8(out).ok()
    }

    /// Streams the BAL text to `w`: the header, the observations, the cameras, the points.
    fn write_observations(
        &self,
        obs: &[BalObservation],
        w: &mut dyn std::io::Write,
    ) -> std::io::Result<()> {
        writeln!(
            w,
            "{} {} {}",
            self.cameras.len(),
            self.points.len(),
            obs.len()
        )?;
        for o in obs {
            writeln!(w, "{} {} {} {}", o.camera, o.point, o.uv.x, o.uv.y)?;
        }
        for i in 0..self.cameras.len() {
            for v in self.camera(i).params() {
                writeln!(w, "{v}")?;
            }
        }
        for j in 0..self.points.len() {
            for v in self.point(j).iter() {
                writeln!(w, "{v}")?;
            }
        }
        Ok(())
    }

    /// Writes the current estimates to `path` atomically (see [`write_atomic`]), streamed
    /// through a buffer: memory beyond the problem's own is the list of observations.
    pub fn write(&self, path: &Path) -> Result<(), WriteError> {
        let obs = self.observations().ok_or_else(|| WriteError::Io {
            path: path.to_path_buf(),
            source: std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                "an observation connects a vertex that is not one of the problem's cameras \
                 and points",
            ),
        })?;
        write_atomic_with(path, |w| self.write_observations(&obs, w))
    }
}
