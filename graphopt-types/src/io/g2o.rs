//! The g2o text format: one element per line, `TAG field…`.
//!
//! Vertices: `TAG id estimate…`; edges: `TAG id₁ … idₙ measurement… information…` with the
//! information matrix as its upper triangle, row-major; `FIX id…` holds vertices constant;
//! `#` starts a comment. Ids may be sparse and need not start at 0: they are mapped to
//! handles here, at the I/O boundary. Unknown tags are skipped and counted.
//!
//! Each type says how it reads and writes itself ([`G2oVertex`], [`G2oEdge`]); the table in
//! [`Tags`] maps tags to types, and new types are added there.

use std::any::TypeId;
use std::collections::BTreeMap;

// Hash maps keyed by file ids and tags, looked up once or twice per line: foldhash's seeded
// hasher instead of SipHash (which was an eighth of reading a 2D file), still randomized
// against crafted ids.
use foldhash::HashMap;
use std::fmt::Write as _;
use std::path::Path;

use graphopt_core::{AnyVertexId, Edge, Graph, GraphError, Vertex, VertexSet};

use super::{write_atomic, Fields, ParseError, ReadError, WriteError};

/// A vertex type with a g2o tag.
pub trait G2oVertex: Vertex {
    /// The tag, e.g. `VERTEX_SE2`.
    const TAG: &'static str;
    /// Reads the estimate (the fields after the id).
    fn read_g2o(fields: &mut Fields<'_>) -> Result<Self, ParseError>;
    /// Writes the estimate (each field preceded by a space).
    fn write_g2o(&self, out: &mut String);
}

/// An edge type with a g2o tag.
pub trait G2oEdge<const E: usize, const D: usize>: Edge<E, D> {
    /// The tag, e.g. `EDGE_SE2`.
    const TAG: &'static str;
    /// Reads measurement and information (the fields after the vertex ids).
    fn read_g2o(
        ids: <Self::Vertices as VertexSet>::Ids,
        fields: &mut Fields<'_>,
        context: &ReadContext,
    ) -> Result<Self, ParseError>;
    /// Writes measurement and information (each field preceded by a space).
    fn write_g2o(&self, out: &mut String, context: &WriteContext<'_>);
}

/// What an edge may need from the rest of the file while being read (parameters).
#[derive(Default, Debug, Clone)]
pub struct ReadContext {
    /// Parameter blocks (`PARAMS_*` lines) by id: tag and values.
    pub params: BTreeMap<i64, (String, Vec<f64>)>,
}

/// What an edge may need while being written (the file's parameter ids).
pub struct WriteContext<'a> {
    /// Parameter blocks by id.
    pub params: &'a BTreeMap<i64, (String, Vec<f64>)>,
}

/// A graph read from (or to be written to) a g2o file, with its file ids.
#[derive(Default)]
pub struct G2oGraph {
    /// The graph.
    pub graph: Graph,
    /// File id of each vertex, by insertion index.
    pub file_ids: Vec<i64>,
    /// Vertex handle of each file id.
    pub by_id: HashMap<i64, AnyVertexId>,
    /// Unknown tags skipped while reading, with their counts.
    pub skipped: BTreeMap<String, usize>,
    /// Parameter blocks (`PARAMS_*` lines).
    pub context: ReadContext,
    /// File ids of the vertices created at identity/origin because an edge referred to them
    /// and no vertex line defined them ([`ReadOptions::create_missing_vertices`]), in order.
    pub created_vertices: Vec<i64>,
    /// While parsing with [`ReadOptions::create_missing_vertices`]: how to create each vertex
    /// type (by Rust type name) at its identity/origin.
    missing: Option<HashMap<&'static str, VertexCreator>>,
    /// Line numbers (1-based) whose information matrix was repaired
    /// ([`ReadOptions::repair_information`]), in file order.
    pub repaired_information: Vec<usize>,
}

/// How to read a g2o file, beyond the tag table.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ReadOptions {
    /// When an edge refers to an id that no vertex line defined, create a vertex of the type
    /// the edge expects at that position, at its identity/origin (the vertex types registered
    /// with [`Tags::origin`]), instead of reporting an error. This reads edges-only files; an
    /// initial guess ([`crate::init`]) should then replace the estimates. Unless a `FIX` line
    /// fixes a vertex, the first created vertex is fixed (the gauge).
    pub create_missing_vertices: bool,
    /// Replace each information matrix that is not positive definite by the nearest positive
    /// definite one ([`crate::io::nearest_positive_definite`]) instead of reporting an error;
    /// the lines are listed in [`G2oGraph::repaired_information`].
    pub repair_information: bool,
}

type LineReader = fn(&mut G2oGraph, &mut Fields<'_>) -> Result<(), ParseError>;
type VertexWriter = fn(&Graph, AnyVertexId, &mut String);
type EdgeWriter = fn(&G2oGraph, &mut String) -> usize;
type VertexCreator = fn(&mut G2oGraph, i64) -> AnyVertexId;

/// The tag table: which type reads and writes each tag.
pub struct Tags {
    readers: HashMap<&'static str, LineReader>,
    vertex_writers: HashMap<TypeId, (&'static str, VertexWriter)>,
    edge_writers: Vec<EdgeWriter>,
    origins: HashMap<&'static str, VertexCreator>,
}

/// The id token of a vertex line: an integer no vertex of `g` has yet (g2o and TORO lines).
pub(crate) fn new_vertex_id(g: &G2oGraph, f: &mut Fields<'_>) -> Result<i64, ParseError> {
    let tok = f.token("a vertex id")?;
    let id: i64 = tok
        .parse()
        .map_err(|_| f.error_at(tok, "an integer vertex id"))?;
    if g.by_id.contains_key(&id) {
        return Err(f.error_at(
            tok,
            format!("a new vertex id (vertex {id} is already defined)"),
        ));
    }
    Ok(id)
}

fn read_vertex<V: G2oVertex>(g: &mut G2oGraph, f: &mut Fields<'_>) -> Result<(), ParseError> {
    let id = new_vertex_id(g, f)?;
    let v = V::read_g2o(f)?;
    f.finish()?;
    g.add_vertex(id, v);
    Ok(())
}

fn read_edge<Ed: G2oEdge<E, D>, const E: usize, const D: usize>(
    g: &mut G2oGraph,
    f: &mut Fields<'_>,
) -> Result<(), ParseError> {
    let n = <Ed::Vertices as VertexSet>::N;
    let mut any = Vec::with_capacity(n);
    let mut toks = Vec::with_capacity(n);
    for k in 0..n {
        let tok = f.token_with(&|| format!("vertex id #{} of the edge", k + 1))?;
        let id: i64 = tok
            .parse()
            .map_err(|_| f.error_at(tok, "an integer vertex id"))?;
        let v = match g.by_id.get(&id) {
            Some(&v) => v,
            None => create_missing_vertex(g, id, <Ed::Vertices as VertexSet>::type_name(k))
                .ok_or_else(|| {
                    f.error_at(
                        tok,
                        format!("the id of a defined vertex (vertex {id} is not defined)"),
                    )
                })?,
        };
        if toks.iter().any(|&(_, other)| other == id) {
            return Err(f.error_at(
                tok,
                format!("two different vertices (the edge connects vertex {id} to itself)"),
            ));
        }
        any.push(v);
        toks.push((tok, id));
    }
    let ids = <Ed::Vertices as VertexSet>::resolve(&g.graph, &any).map_err(|k| {
        let (tok, _) = toks[k.min(n - 1)];
        f.error_at(
            tok,
            format!(
                "a vertex of type {} for position {} of {}",
                short_type_name(<Ed::Vertices as VertexSet>::type_name(k.min(n - 1))),
                k + 1,
                Ed::TAG
            ),
        )
    })?;
    let edge = Ed::read_g2o(ids, f, &g.context)?;
    f.finish()?;
    g.graph.add_edge(edge).map_err(|e| match e {
        GraphError::SelfLoop { .. } | GraphError::UnknownVertex { .. } => {
            f.error_line(format!("a valid edge ({e})"))
        }
    })?;
    Ok(())
}

/// With [`ReadOptions::create_missing_vertices`], creates vertex `id` of the type named
/// `type_name` at its identity/origin; `None` without the option or for a type with no
/// registered origin.
fn create_missing_vertex(g: &mut G2oGraph, id: i64, type_name: &str) -> Option<AnyVertexId> {
    let create = *g.missing.as_ref()?.get(type_name)?;
    let v = create(g, id);
    g.created_vertices.push(id);
    Some(v)
}

fn create_origin_vertex<V: Vertex + Default>(g: &mut G2oGraph, id: i64) -> AnyVertexId {
    g.add_vertex(id, V::default()).untyped()
}

fn write_vertex<V: G2oVertex>(graph: &Graph, id: AnyVertexId, out: &mut String) {
    let v = graph.vertex(
        graph
            .typed::<V>(id)
            .expect("writer registered for this type"),
    );
    v.write_g2o(out);
}

fn write_edges<Ed: G2oEdge<E, D>, const E: usize, const D: usize>(
    g: &G2oGraph,
    out: &mut String,
) -> usize {
    let ctx = WriteContext {
        params: &g.context.params,
    };
    let edges = g.graph.edges_of::<Ed, E, D>();
    let mut idx = Vec::new();
    for e in edges {
        idx.clear();
        <Ed::Vertices as VertexSet>::indices(&e.vertices(), &mut idx);
        out.push_str(Ed::TAG);
        for &(global, _) in &idx {
            let _ = write!(out, " {}", g.file_ids[global as usize]);
        }
        e.write_g2o(out, &ctx);
        out.push('\n');
    }
    edges.len()
}

fn short_type_name(s: &str) -> &str {
    s.rsplit("::").next().unwrap_or(s)
}

impl Tags {
    /// An empty table.
    pub fn empty() -> Self {
        Self {
            readers: HashMap::default(),
            vertex_writers: HashMap::default(),
            edge_writers: Vec::new(),
            origins: HashMap::default(),
        }
    }

    /// Registers a vertex type.
    pub fn vertex<V: G2oVertex>(&mut self) -> &mut Self {
        self.readers.insert(V::TAG, read_vertex::<V>);
        self.vertex_writers
            .insert(TypeId::of::<V>(), (V::TAG, write_vertex::<V>));
        self
    }

    /// Registers an edge type.
    pub fn edge<Ed: G2oEdge<E, D>, const E: usize, const D: usize>(&mut self) -> &mut Self {
        self.readers.insert(Ed::TAG, read_edge::<Ed, E, D>);
        self.edge_writers.push(write_edges::<Ed, E, D>);
        self
    }

    /// Registers a reader for a tag that is neither a vertex nor an edge (parameters).
    pub fn line(&mut self, tag: &'static str, reader: LineReader) -> &mut Self {
        self.readers.insert(tag, reader);
        self
    }

    /// Declares `V::default()` as the identity/origin of vertex type `V`: the estimate of a
    /// vertex created by [`ReadOptions::create_missing_vertices`].
    pub fn origin<V: Vertex + Default>(&mut self) -> &mut Self {
        self.origins
            .insert(std::any::type_name::<V>(), create_origin_vertex::<V>);
        self
    }

    /// Every type graphopt-types ships.
    pub fn standard() -> Self {
        let mut t = Self::empty();
        crate::register_g2o_tags(&mut t);
        t.origin::<crate::VertexSE2>()
            .origin::<crate::VertexPointXY>()
            .origin::<crate::VertexSE3>()
            .origin::<crate::VertexPointXYZ>()
            .origin::<crate::slam3d::VertexSE3Expmap>()
            .origin::<crate::sim3::VertexSim3Expmap>();
        t
    }
}

impl G2oGraph {
    /// An empty graph.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a vertex with a file id (which must be new).
    pub fn add_vertex<V: Vertex>(&mut self, file_id: i64, v: V) -> graphopt_core::VertexId<V> {
        let h = self.graph.add_vertex(v);
        self.file_ids.push(file_id);
        self.by_id.insert(file_id, h.untyped());
        h
    }

    /// The handle of a file id, typed.
    pub fn id<V: Vertex>(&self, file_id: i64) -> Option<graphopt_core::VertexId<V>> {
        self.graph.typed::<V>(*self.by_id.get(&file_id)?)
    }

    /// The file id of a vertex.
    pub fn file_id(&self, v: impl Into<AnyVertexId>) -> i64 {
        self.file_ids[v.into().index()]
    }

    /// Reads a g2o file with the standard tag table, plain or gzip-compressed (by content).
    pub fn read(path: &Path) -> Result<Self, ReadError> {
        let text = super::read_file(path)?;
        Self::parse_bytes(&text, &Tags::standard()).map_err(|error| ReadError::Parse {
            path: path.to_path_buf(),
            error,
        })
    }

    /// Parses g2o text with the standard tag table.
    pub fn parse(text: &str) -> Result<Self, ParseError> {
        Self::parse_bytes(text.as_bytes(), &Tags::standard())
    }

    /// Reads a g2o file with the standard tag table, calling `progress(bytes_parsed, bytes_total)`
    /// about every 1 % of the file and once at the end (for a progress indicator).
    pub fn read_with_progress(
        path: &Path,
        progress: &mut dyn FnMut(u64, u64),
    ) -> Result<Self, ReadError> {
        let text = super::read_file(path)?;
        Self::parse_bytes_with_progress(&text, &Tags::standard(), progress).map_err(|error| {
            ReadError::Parse {
                path: path.to_path_buf(),
                error,
            }
        })
    }

    /// [`read_with`](Self::read_with), calling `progress` as
    /// [`read_with_progress`](Self::read_with_progress) does.
    pub fn read_with_options_progress(
        path: &Path,
        options: ReadOptions,
        progress: &mut dyn FnMut(u64, u64),
    ) -> Result<Self, ReadError> {
        let text = std::fs::read(path).map_err(|source| ReadError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse_impl(&text, &Tags::standard(), options, progress).map_err(|error| {
            ReadError::Parse {
                path: path.to_path_buf(),
                error,
            }
        })
    }

    /// Parses g2o text with a given tag table. Not UTF-8, or binary, is an error on the first
    /// offending line.
    pub fn parse_bytes(bytes: &[u8], tags: &Tags) -> Result<Self, ParseError> {
        Self::parse_bytes_with_progress(bytes, tags, &mut |_, _| {})
    }

    /// [`parse_bytes`](Self::parse_bytes), calling `progress(bytes_parsed, bytes_total)` about
    /// every 1 % of the input and once at the end.
    pub fn parse_bytes_with_progress(
        bytes: &[u8],
        tags: &Tags,
        progress: &mut dyn FnMut(u64, u64),
    ) -> Result<Self, ParseError> {
        Self::parse_impl(bytes, tags, ReadOptions::default(), progress)
    }

    /// Reads a g2o file with the standard tag table and the given options.
    pub fn read_with(path: &Path, options: ReadOptions) -> Result<Self, ReadError> {
        let text = super::read_file(path)?;
        Self::parse_bytes_with(&text, &Tags::standard(), options).map_err(|error| {
            ReadError::Parse {
                path: path.to_path_buf(),
                error,
            }
        })
    }

    /// [`parse_bytes`](Self::parse_bytes) with options, e.g. to read edges-only files:
    ///
    /// ```
    /// use graphopt_types::io::g2o::{G2oGraph, ReadOptions, Tags};
    /// let text = "EDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\n";
    /// assert!(G2oGraph::parse(text).is_err());
    /// let options = ReadOptions { create_missing_vertices: true, ..Default::default() };
    /// let g = G2oGraph::parse_bytes_with(text.as_bytes(), &Tags::standard(), options).unwrap();
    /// assert_eq!(g.created_vertices, [0, 1]);
    /// assert!(g.graph.is_fixed(g.by_id[&0]));
    /// ```
    pub fn parse_bytes_with(
        bytes: &[u8],
        tags: &Tags,
        options: ReadOptions,
    ) -> Result<Self, ParseError> {
        Self::parse_impl(bytes, tags, options, &mut |_, _| {})
    }

    /// [`parse_bytes_with`](Self::parse_bytes_with) reporting progress as
    /// [`parse_bytes_with_progress`](Self::parse_bytes_with_progress) does.
    pub fn parse_bytes_with_options_and_progress(
        bytes: &[u8],
        tags: &Tags,
        options: ReadOptions,
        progress: &mut dyn FnMut(u64, u64),
    ) -> Result<Self, ParseError> {
        Self::parse_impl(bytes, tags, options, progress)
    }

    fn parse_impl(
        bytes: &[u8],
        tags: &Tags,
        options: ReadOptions,
        progress: &mut dyn FnMut(u64, u64),
    ) -> Result<Self, ParseError> {
        let mut g = G2oGraph::new();
        if options.create_missing_vertices {
            g.missing = Some(tags.origins.clone());
        }
        let mut fix: Vec<(usize, i64, String, usize)> = Vec::new();
        let total = bytes.len() as u64;
        let step = (total / 100).max(1);
        let (mut parsed, mut next_report) = (0u64, step);
        // The lines as `split(|&b| b == b'\n')` gives them, found by memchr (a byte at a time,
        // the splitting and the comment and NUL scans were a tenth of reading a file).
        let mut rest = Some(bytes);
        let lines = std::iter::from_fn(move || {
            let r = rest?;
            Some(match memchr::memchr(b'\n', r) {
                Some(k) => {
                    rest = Some(&r[k + 1..]);
                    &r[..k]
                }
                None => {
                    rest = None;
                    r
                }
            })
        });
        for (i, raw) in lines.enumerate() {
            let line_no = i + 1;
            parsed += raw.len() as u64 + 1;
            if parsed >= next_report {
                progress(parsed.min(total), total);
                next_report = parsed + step;
            }
            let Ok(line) = std::str::from_utf8(raw) else {
                return Err(ParseError {
                    line: line_no,
                    column: 0,
                    token: String::new(),
                    expected: "text (this line is not valid UTF-8: is the file binary?)".into(),
                });
            };
            if memchr::memchr(0, raw).is_some() {
                return Err(ParseError {
                    line: line_no,
                    column: 0,
                    token: String::new(),
                    expected: "text (this line holds NUL bytes: is the file binary?)".into(),
                });
            }
            // `#` is ASCII: its byte offset is a char boundary.
            let line = memchr::memchr(b'#', raw).map_or(line, |k| &line[..k]);
            let mut f =
                Fields::new(line, line_no).with_repair_information(options.repair_information);
            let Some(tag) = f.next_token() else { continue };
            if tag == "FIX" {
                let mut any = false;
                while let Some(tok) = f.next_token() {
                    let id: i64 = tok
                        .parse()
                        .map_err(|_| f.error_at(tok, "an integer vertex id"))?;
                    let col = tok.as_ptr() as usize - line.as_ptr() as usize + 1;
                    fix.push((line_no, id, tok.to_string(), col));
                    any = true;
                }
                if !any {
                    return Err(f.error_line("at least one vertex id after FIX"));
                }
                continue;
            }
            match tags.readers.get(tag) {
                Some(reader) => reader(&mut g, &mut f)?,
                None => *g.skipped.entry(tag.to_string()).or_default() += 1,
            }
            if f.repaired() > 0 {
                g.repaired_information.push(line_no);
            }
        }
        for (line, id, token, column) in fix {
            let v = *g.by_id.get(&id).ok_or(ParseError {
                line,
                column,
                token,
                expected: format!(
                    "the id of a defined vertex (FIX names vertex {id}, which is not defined)"
                ),
            })?;
            g.graph.set_fixed(v, true);
        }
        g.missing = None;
        if g.graph.num_fixed() == 0 {
            if let Some(first) = g.created_vertices.first() {
                g.graph.set_fixed(g.by_id[first], true);
            }
        }
        progress(total, total);
        Ok(g)
    }

    /// The g2o text of the graph: parameters, vertices (in insertion order), edges, `FIX` lines.
    /// Returns the text and the number of edges whose type has no g2o tag (not written).
    ///
    /// The `FIX` lines come last: g2o reads them anywhere, but GTSAM's `readG2o` stops reading
    /// edges at the first line it does not know (a `FIX` between the vertices and the edges left
    /// it with none of a simulated world's 38,420 edges).
    pub fn to_text(&self, tags: &Tags) -> (String, usize) {
        let mut out = String::new();
        for (id, (tag, values)) in &self.context.params {
            let _ = write!(out, "{tag} {id}");
            super::write_numbers(&mut out, values);
            out.push('\n');
        }
        let mut fixed = Vec::new();
        for v in 0..self.graph.num_vertices() {
            let id = self.graph.any_vertex(v).expect("in range");
            if let Some((tag, w)) = tags.vertex_writers.get(&self.graph.vertex_type_id(id)) {
                let _ = write!(out, "{tag} {}", self.file_ids[v]);
                w(&self.graph, id, &mut out);
                out.push('\n');
            }
            if self.graph.is_fixed(id) {
                fixed.push(self.file_ids[v]);
            }
        }
        let mut written = 0;
        for w in &tags.edge_writers {
            written += w(self, &mut out);
        }
        for chunk in fixed.chunks(16) {
            out.push_str("FIX");
            for id in chunk {
                let _ = write!(out, " {id}");
            }
            out.push('\n');
        }
        (out, self.graph.num_edges() - written)
    }

    /// Writes the graph to `path` atomically (see [`write_atomic`]).
    pub fn write(&self, path: &Path) -> Result<usize, WriteError> {
        let (text, unwritten) = self.to_text(&Tags::standard());
        write_atomic(path, text.as_bytes())?;
        Ok(unwritten)
    }
}
