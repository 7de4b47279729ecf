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

use super::{write_atomic_with, ParseError, ReadError, WriteError};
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

/// A token stream over the text of a file. Tokens are separated by ASCII whitespace (`\n`
/// included, so line breaks may fall anywhere, and `\r` of CRLF files); the line and column of a
/// token are counted only when an error needs them.
struct Tokens<'a> {
    text: &'a str,
    /// The text after the last token handed out.
    rest: &'a str,
}

/// Whether `b` separates tokens: ASCII whitespace, as [`u8::is_ascii_whitespace`] (space, `\t`,
/// `\n`, `\x0C`, `\r`), as one comparison and one bit test.
#[inline(always)]
fn is_separator(b: u8) -> bool {
    const MASK: u64 = (1 << b' ') | (1 << b'\t') | (1 << b'\n') | (1 << 0x0C) | (1 << b'\r');
    b <= b' ' && (MASK >> b) & 1 == 1
}

/// The end of the token that starts at `start` of `bytes`: the first separator after it, or
/// the end of `bytes`.
///
/// Eight bytes at a time: a byte at most `b' '` (every separator is one) is found in a word
/// with the exact "has a byte less than n" test, `(w - 0x21…21) & !w & 0x80…80`, whose lowest
/// set bit marks the first such byte (bytes above it may be marked falsely, through the borrow;
/// bytes of 0x80 and above never are). Splitting the text into lines, then each line into
/// fields, with a char-boundary check per token, was about 40 % of the reader's instructions.
#[inline(always)]
fn token_end(bytes: &[u8], start: usize) -> usize {
    const ONES: u64 = u64::from_le_bytes([0x01; 8]);
    const HIGHS: u64 = u64::from_le_bytes([0x80; 8]);
    let mut i = start;
    while let Some(word) = bytes.get(i..i + 8) {
        let w = u64::from_le_bytes(word.try_into().expect("8 bytes"));
        let low = w.wrapping_sub(ONES * 0x21) & !w & HIGHS;
        if low == 0 {
            i += 8;
            continue;
        }
        let at = i + (low.trailing_zeros() / 8) as usize;
        if is_separator(bytes[at]) {
            return at;
        }
        // A control character that is not whitespace belongs to the token: go on past it.
        i = at + 1;
    }
    while i < bytes.len() && !is_separator(bytes[i]) {
        i += 1;
    }
    i
}

impl<'a> Tokens<'a> {
    fn new(text: &'a str) -> Self {
        Self { text, rest: text }
    }

    #[inline(always)]
    fn next_token(&mut self) -> Option<&'a str> {
        let bytes = self.rest.as_bytes();
        let mut start = 0;
        while start < bytes.len() && is_separator(bytes[start]) {
            start += 1;
        }
        if start == bytes.len() {
            self.rest = "";
            return None;
        }
        let end = token_end(bytes, start);
        // Both ends are next to ASCII bytes (or the ends of the text): char boundaries.
        let (head, rest) = self.rest.split_at(end);
        self.rest = rest;
        Some(&head[start..])
    }

    /// An error at token `tok` (a slice of the text), with its 1-based line and column.
    #[cold]
    fn error_at(&self, tok: &str, expected: impl Into<String>) -> ParseError {
        let at = tok.as_ptr() as usize - self.text.as_ptr() as usize;
        let before = &self.text.as_bytes()[..at];
        let line_start = before
            .iter()
            .rposition(|&b| b == b'\n')
            .map_or(0, |n| n + 1);
        ParseError {
            line: 1 + before.iter().filter(|&&b| b == b'\n').count(),
            column: at - line_start + 1,
            token: tok.to_string(),
            expected: expected.into(),
        }
    }

    /// The error at the end of the text: on its last line (the one after its last `\n`).
    #[cold]
    fn error_at_end(&self, expected: String) -> ParseError {
        ParseError {
            line: 1 + self.text.bytes().filter(|&b| b == b'\n').count(),
            column: 0,
            token: String::new(),
            expected,
        }
    }

    // What was expected is described by a closure, formatted only on an error: formatting it
    // for every token was half of the reading time.
    #[inline(always)]
    fn token(&mut self, what: &dyn Fn() -> String) -> Result<&'a str, ParseError> {
        match self.next_token() {
            Some(t) => Ok(t),
            None => {
                Err(self.error_at_end(format!("{} (the file ends here: is it truncated?)", what())))
            }
        }
    }

    #[inline(always)]
    fn count(&mut self, what: &dyn Fn() -> String) -> Result<(usize, &'a str), ParseError> {
        let expected = || format!("a non-negative integer ({})", what());
        let tok = self.token(&expected)?;
        // Up to 19 decimal digits always fit in a u64: the common case without `parse`'s
        // checks (a fifth of its instructions per index). Anything else (a sign, more digits,
        // another character) goes to `parse`, which decides as it always did.
        let digits = tok.as_bytes();
        if digits.len() <= 19 && digits.iter().all(u8::is_ascii_digit) {
            let n = digits
                .iter()
                .fold(0u64, |n, &d| n * 10 + u64::from(d - b'0'));
            if let Ok(n) = usize::try_from(n) {
                return Ok((n, tok));
            }
        }
        match tok.parse::<usize>() {
            Ok(n) => Ok((n, tok)),
            Err(_) => Err(self.error_at(tok, expected())),
        }
    }

    #[inline(always)]
    fn index(
        &mut self,
        what: &dyn Fn() -> String,
        bound: usize,
        kind: &str,
    ) -> Result<usize, ParseError> {
        let (i, tok) = self.count(what)?;
        if i >= bound {
            return Err(self.error_at(
                tok,
                format!(
                    "{} below {bound} (the header announces {bound} {kind})",
                    what()
                ),
            ));
        }
        Ok(i)
    }

    #[inline(always)]
    fn f64(&mut self, what: impl Fn() -> String) -> Result<f64, ParseError> {
        let tok = self.token(&|| format!("a number ({})", what()))?;
        match tok.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            Ok(_) => Err(self.error_at(tok, format!("a finite number ({})", what()))),
            Err(_) => Err(self.error_at(tok, format!("a number ({})", what()))),
        }
    }
}

/// The error on the line of byte `at`: the file is not text (`what` says why).
fn binary_error(bytes: &[u8], at: usize, what: &str) -> ParseError {
    ParseError {
        line: 1 + bytes[..at].iter().filter(|&&b| b == b'\n').count(),
        column: 0,
        token: String::new(),
        expected: format!("text (this line {what}: is the file binary?)"),
    }
}

/// The text of `bytes`, or an error on the first line that is not UTF-8.
fn text_of(bytes: &[u8]) -> Result<&str, ParseError> {
    std::str::from_utf8(bytes).map_err(|e| binary_error(bytes, e.valid_up_to(), "is not UTF-8"))
}

/// The error on the first line that holds a NUL byte, if one does.
fn nul_error(bytes: &[u8]) -> Option<ParseError> {
    let at = bytes.iter().position(|&b| b == 0)?;
    Some(binary_error(bytes, at, "holds NUL bytes"))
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
        // A NUL byte is not a separator: it would sit in a token, which would then fail to
        // parse. So a file that parses holds none, and the scan for one (a pass over the whole
        // file) is needed only on an error, which it replaces as before: a file holding a NUL
        // is reported as binary, whatever else is wrong with it.
        Self::parse_text(text).map_err(|e| nul_error(bytes).unwrap_or(e))
    }

    /// Parses text that is known to be UTF-8 (NUL bytes not looked for: see [`Self::parse_bytes`]).
    fn parse_text(text: &str) -> Result<Self, ParseError> {
        let bytes = text.as_bytes();
        let mut toks = Tokens::new(text);
        let (nc, first) = toks.count(&|| "number of cameras".into())?;
        // Positioned now: the header may span lines.
        let mut header_error = toks.error_at(first, "");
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

        // The vertices first, at placeholder estimates (the counts fit the file), so that each
        // observation becomes its edge as it is read: no list of observations in between. The
        // graph is the same as adding the cameras, the points, then the edges: vertices and
        // edges in the file's order.
        let mut problem = BalProblem::new();
        problem.cameras.reserve(nc);
        for _ in 0..nc {
            problem.add_camera(VertexBalCamera::from_params(&[0.0; 9]));
        }
        problem.points.reserve(np);
        for _ in 0..np {
            problem.add_point(Vector3::zeros());
        }
        for k in 0..no {
            let c = toks.index(
                &|| format!("camera index of observation {k}"),
                nc,
                "cameras",
            )?;
            let p = toks.index(&|| format!("point index of observation {k}"), np, "points")?;
            let x = toks.f64(|| format!("x of observation {k}"))?;
            let y = toks.f64(|| format!("y of observation {k}"))?;
            problem.add_observation(c, p, Vector2::new(x, y));
        }
        for i in 0..nc {
            let mut v = [0.0; 9];
            for (k, slot) in v.iter_mut().enumerate() {
                *slot = toks.f64(|| format!("{} of camera {i}", CAMERA_PARAMETER_NAMES[k]))?;
            }
            *problem.graph.vertex_mut(problem.cameras[i]) = VertexBalCamera::from_params(&v);
        }
        for j in 0..np {
            let mut v = [0.0; 3];
            for (k, slot) in v.iter_mut().enumerate() {
                *slot = toks.f64(|| format!("{} of point {j}", ["X", "Y", "Z"][k]))?;
            }
            problem.graph.vertex_mut(problem.points[j]).0 = Vector3::from(v);
        }
        if let Some(tok) = toks.next_token() {
            return Err(toks.error_at(
                tok,
                format!(
                    "the end of the file (the header announces {nc} cameras, {np} points and \
                     {no} observations, all read)"
                ),
            ));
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
