//! File formats: g2o text files ([`g2o`]), TORO pose graphs ([`toro`]) and BAL
//! bundle-adjustment problems ([`bal`]).
//!
//! Readers never panic on bad input: every problem is a [`ReadError`] naming the file, the
//! line, the offending token and what was expected. Writers use shortest round-trip float
//! formatting (Rust's `Display` for `f64`, locale-free), and write atomically: a temporary file
//! in the same folder, then a rename, so a failed write never destroys an existing file.

pub mod bal;
pub mod g2o;
pub mod toro;

use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};

use nalgebra::SMatrix;
use thiserror::Error;

/// What went wrong on one line of an input file.
#[derive(Debug, Clone, PartialEq)]
pub struct ParseError {
    /// 1-based line number.
    pub line: usize,
    /// 1-based column of the offending token (0 when the problem is the whole line).
    pub column: usize,
    /// The offending token (empty at the end of a line).
    pub token: String,
    /// What was expected there.
    pub expected: String,
}

impl ParseError {
    /// What was expected and what was found, without the position.
    pub fn message(&self) -> String {
        if self.token.is_empty() {
            format!("expected {}, found the end of the line", self.expected)
        } else {
            format!("expected {}, found `{}`", self.expected, self.token)
        }
    }
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.token.is_empty() {
            write!(
                f,
                "line {}: expected {}, found the end of the line",
                self.line, self.expected
            )
        } else {
            write!(
                f,
                "line {}, column {}: expected {}, found `{}`",
                self.line, self.column, self.expected, self.token
            )
        }
    }
}

/// Errors reading a file.
#[derive(Debug, Error)]
pub enum ReadError {
    /// The file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A line could not be parsed (shown as `file:line:column: message`, as compilers do).
    #[error("{}:{}:{}: {}", path.display(), error.line, error.column.max(1), error.message())]
    Parse {
        /// The file (or `<input>` for in-memory text).
        path: PathBuf,
        /// Where and what.
        error: ParseError,
    },
}

impl ReadError {
    /// The parse error, if this is one.
    pub fn parse_error(&self) -> Option<&ParseError> {
        match self {
            Self::Parse { error, .. } => Some(error),
            Self::Io { .. } => None,
        }
    }
}

/// Errors writing a file.
#[derive(Debug, Error)]
pub enum WriteError {
    /// The file could not be written; any existing file at that path is untouched.
    #[error("cannot write {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

/// The whitespace-separated tokens of one line, with positions for error messages.
pub struct Fields<'a> {
    text: &'a str,
    rest: &'a str,
    line: usize,
    repair_information: bool,
    repaired: usize,
}

impl<'a> Fields<'a> {
    /// The tokens of `text`, which is line `line` of its file.
    pub fn new(text: &'a str, line: usize) -> Self {
        Self {
            text,
            rest: text,
            line,
            repair_information: false,
            repaired: 0,
        }
    }

    /// Replace an information matrix that is not positive definite by the nearest positive
    /// definite one ([`nearest_positive_definite`]) instead of reporting an error.
    pub fn with_repair_information(mut self, repair: bool) -> Self {
        self.repair_information = repair;
        self
    }

    /// How many matrices of this line [`upper_triangle`](Self::upper_triangle) repaired.
    pub fn repaired(&self) -> usize {
        self.repaired
    }

    /// Line number.
    pub fn line(&self) -> usize {
        self.line
    }

    fn column_of(&self, tok: &str) -> usize {
        tok.as_ptr() as usize - self.text.as_ptr() as usize + 1
    }

    /// An error at token `tok`.
    pub fn error_at(&self, tok: &str, expected: impl Into<String>) -> ParseError {
        ParseError {
            line: self.line,
            column: self.column_of(tok),
            token: tok.to_string(),
            expected: expected.into(),
        }
    }

    /// An error about the whole line.
    pub fn error_line(&self, expected: impl Into<String>) -> ParseError {
        ParseError {
            line: self.line,
            column: 0,
            token: String::new(),
            expected: expected.into(),
        }
    }

    /// The next token, if any. Tokens are separated by ASCII whitespace (byte scanning: the
    /// Unicode-aware `trim_start`/`find(char::is_whitespace)` were a fifth of reading a BAL
    /// file); any other character belongs to a token, so a stray one is reported in it.
    pub fn next_token(&mut self) -> Option<&'a str> {
        let bytes = self.rest.as_bytes();
        let Some(start) = bytes.iter().position(|b| !b.is_ascii_whitespace()) else {
            self.rest = "";
            return None;
        };
        let end = bytes[start..]
            .iter()
            .position(|b| b.is_ascii_whitespace())
            .map_or(bytes.len(), |e| start + e);
        // Both ends are next to ASCII bytes (or the ends of the text): char boundaries.
        let tok = &self.rest[start..end];
        self.rest = &self.rest[end..];
        Some(tok)
    }

    /// The next token without consuming it, if any.
    pub fn peek_token(&self) -> Option<&'a str> {
        self.rest.split_whitespace().next()
    }

    /// The next token, or an error naming what was expected.
    pub fn token(&mut self, what: &str) -> Result<&'a str, ParseError> {
        self.token_with(&|| what.to_string())
    }

    /// As [`token`](Self::token), what was expected described by a closure, formatted only
    /// on an error (a message formatted per token was a tenth of reading a file).
    pub fn token_with(&mut self, what: &dyn Fn() -> String) -> Result<&'a str, ParseError> {
        self.next_token().ok_or_else(|| self.error_line(what()))
    }

    /// The next token as a finite number.
    pub fn f64(&mut self, what: &str) -> Result<f64, ParseError> {
        self.f64_described(&|| what.to_string())
    }

    /// As [`f64`](Self::f64), what was expected described by a closure: the messages are
    /// formatted only on an error (formatting them for every field was most of a read).
    pub fn f64_described(&mut self, what: &dyn Fn() -> String) -> Result<f64, ParseError> {
        let tok = self
            .next_token()
            .ok_or_else(|| self.error_line(format!("a number ({})", what())))?;
        match tok.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            Ok(_) => Err(self.error_at(tok, format!("a finite number ({})", what()))),
            Err(_) => Err(self.error_at(tok, format!("a number ({})", what()))),
        }
    }

    /// The next token as an integer id.
    pub fn id(&mut self, what: &str) -> Result<i64, ParseError> {
        let expected = || format!("an integer id ({what})");
        let tok = self
            .next_token()
            .ok_or_else(|| self.error_line(expected()))?;
        tok.parse::<i64>()
            .map_err(|_| self.error_at(tok, expected()))
    }

    /// The next token as a non-negative count.
    pub fn count(&mut self, what: &str) -> Result<usize, ParseError> {
        let expected = || format!("a non-negative integer ({what})");
        let tok = self
            .next_token()
            .ok_or_else(|| self.error_line(expected()))?;
        tok.parse::<usize>()
            .map_err(|_| self.error_at(tok, expected()))
    }

    /// `N` numbers.
    pub fn array<const N: usize>(&mut self, what: &str) -> Result<[f64; N], ParseError> {
        let mut out = [0.0; N];
        for (i, v) in out.iter_mut().enumerate() {
            *v = self.f64_described(&|| format!("{what} #{}", i + 1))?;
        }
        Ok(out)
    }

    /// A symmetric matrix given as its upper triangle, row-major (g2o's information format);
    /// it must be positive semi-definite, unless the fields repair information matrices
    /// ([`with_repair_information`](Self::with_repair_information)): then one that is not
    /// positive definite is replaced by the nearest positive-definite one.
    pub fn upper_triangle<const N: usize>(
        &mut self,
        what: &str,
    ) -> Result<SMatrix<f64, N, N>, ParseError> {
        let mut m = SMatrix::<f64, N, N>::zeros();
        let first = self.rest.trim_start();
        for i in 0..N {
            for j in i..N {
                let v = self.f64_described(&|| format!("{what} entry ({},{})", i + 1, j + 1))?;
                m[(i, j)] = v;
                m[(j, i)] = v;
            }
        }
        if self.repair_information {
            if let Some(fixed) = nearest_positive_definite(&m) {
                self.repaired += 1;
                return Ok(fixed);
            }
            if m.cholesky().is_some() {
                return Ok(m);
            }
            let tok = first.split_whitespace().next().unwrap_or("");
            return Err(self.error_at(
                tok,
                format!("a {what} matrix with a positive eigenvalue (this one cannot be repaired)"),
            ));
        }
        if !is_psd(&m) {
            let tok = first.split_whitespace().next().unwrap_or("");
            return Err(self.error_at(
                tok,
                format!("a positive semi-definite {what} matrix (--repair-information replaces one that is not by the nearest positive-definite matrix)"),
            ));
        }
        Ok(m)
    }

    /// Checks that the line has no tokens left.
    pub fn finish(&mut self) -> Result<(), ParseError> {
        match self.next_token() {
            None => Ok(()),
            Some(tok) => Err(self.error_at(tok, "the end of the line")),
        }
    }
}

/// Eigenvalues of a repaired information matrix are at least this fraction of its largest.
pub const REPAIR_EIGENVALUE_FLOOR: f64 = 1e-6;

/// `None` if the symmetric matrix `m` is positive definite (its Cholesky factorization
/// succeeds): it is kept as it is. Otherwise the nearest positive-definite matrix: `m = V Λ Vᵀ`
/// by symmetric eigendecomposition, each eigenvalue raised to at least
/// [`REPAIR_EIGENVALUE_FLOOR`] times the largest, `V Λ' Vᵀ` (symmetrized). (With the floor at 0
/// this is the nearest positive semi-definite matrix in the Frobenius norm; the floor keeps the
/// result invertible without weighting the repaired directions much.) `Some` of the matrix
/// itself is never returned; a matrix with no positive eigenvalue cannot be repaired and gives
/// `None` too, which the caller tells from a positive-definite one by its Cholesky factorization.
///
/// ```
/// use graphopt_types::io::nearest_positive_definite;
/// use nalgebra::Matrix2;
/// assert!(nearest_positive_definite(&Matrix2::new(2.0, 0.0, 0.0, 1.0)).is_none());
/// let m = nearest_positive_definite(&Matrix2::new(1.0, 2.0, 2.0, 1.0)).unwrap(); // λ = 3, −1
/// assert!(m.cholesky().is_some());
/// ```
pub fn nearest_positive_definite<const N: usize>(
    m: &SMatrix<f64, N, N>,
) -> Option<SMatrix<f64, N, N>> {
    if m.cholesky().is_some() {
        return None;
    }
    let eig = nalgebra::DMatrix::from_column_slice(N, N, m.as_slice()).symmetric_eigen();
    let largest = eig
        .eigenvalues
        .iter()
        .fold(f64::NEG_INFINITY, |a, &l| a.max(l));
    if !(largest > 0.0 && largest.is_finite()) {
        return None;
    }
    let floor = REPAIR_EIGENVALUE_FLOOR * largest;
    let v = &eig.eigenvectors;
    let mut out = SMatrix::<f64, N, N>::zeros();
    for (k, &l) in eig.eigenvalues.iter().enumerate() {
        let l = l.max(floor);
        for c in 0..N {
            for r in 0..N {
                out[(r, c)] += l * v[(r, k)] * v[(c, k)];
            }
        }
    }
    let sym = (out + out.transpose()) * 0.5;
    Some(sym)
}

/// Whether a symmetric matrix is positive semi-definite (to a relative tolerance).
///
/// A Cholesky factorization (on the stack) settles the common case, a positive-definite
/// matrix; only a matrix it refuses gets the eigenvalues (a heap matrix and an iterative
/// decomposition per edge were a fifth of reading a 3D file).
pub fn is_psd<const N: usize>(m: &SMatrix<f64, N, N>) -> bool {
    let scale = m.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    if scale == 0.0 || m.cholesky().is_some() {
        return true;
    }
    let eig = nalgebra::DMatrix::from_column_slice(N, N, m.as_slice()).symmetric_eigenvalues();
    eig.iter().all(|&l| l >= -1e-9 * scale)
}

/// Writes the upper triangle of a symmetric matrix, row-major, space-separated.
pub fn write_upper_triangle<const N: usize>(out: &mut String, m: &SMatrix<f64, N, N>) {
    use std::fmt::Write;
    for i in 0..N {
        for j in i..N {
            let _ = write!(out, " {}", m[(i, j)]);
        }
    }
}

/// Writes numbers, space-separated, each preceded by a space.
pub fn write_numbers(out: &mut String, values: &[f64]) {
    use std::fmt::Write;
    for v in values {
        let _ = write!(out, " {v}");
    }
}

/// Largest decompressed size accepted from a gzip file: a guard against decompression bombs.
pub const MAX_DECOMPRESSED_BYTES: u64 = 4 << 30;

/// Whether `bytes` start with the gzip magic number.
pub fn is_gzip(bytes: &[u8]) -> bool {
    bytes.starts_with(&[0x1f, 0x8b])
}

/// The bytes of a file, decompressed if it is gzip (by content, whatever its name).
pub fn read_file(path: &Path) -> Result<Vec<u8>, ReadError> {
    use std::io::Read;
    let io = |source| ReadError::Io {
        path: path.to_path_buf(),
        source,
    };
    let bytes = std::fs::read(path).map_err(io)?;
    if !is_gzip(&bytes) {
        return Ok(bytes);
    }
    let mut out = Vec::new();
    let mut dec = flate2::read::MultiGzDecoder::new(&bytes[..]).take(MAX_DECOMPRESSED_BYTES + 1);
    dec.read_to_end(&mut out).map_err(io)?;
    if out.len() as u64 > MAX_DECOMPRESSED_BYTES {
        return Err(io(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            "gzip content larger than 4 GiB once decompressed",
        )));
    }
    Ok(out)
}

/// Writes `contents` to `path` atomically: a temporary file in the same folder, flushed and
/// synced, then renamed over the target. On any failure the target is untouched.
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<(), WriteError> {
    write_atomic_with(path, |w| w.write_all(contents))
}

/// As [`write_atomic`], the contents streamed by `write` into a buffered writer (so that a
/// large file is never held in memory as one string).
pub fn write_atomic_with(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<(), WriteError> {
    let err = |source| WriteError::Io {
        path: path.to_path_buf(),
        source,
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path.file_name().ok_or_else(|| {
        err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "not a file name",
        ))
    })?;
    let tmp = dir.join(format!(
        ".{}.tmp{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        let mut f = std::io::BufWriter::with_capacity(1 << 20, std::fs::File::create(&tmp)?);
        write(&mut f)?;
        let f = f.into_inner().map_err(|e| e.into_error())?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(err(e));
    }
    Ok(())
}
