//! The file formats, behind one registry: detection by content (plain or gzip-compressed),
//! reading and writing.
//!
//! Detection looks at the first line that is not blank or a comment, in [`Format::ALL`]'s
//! order: three non-negative integers are a BAL header, a TORO tag (`VERTEX2`, `EDGE2`,
//! `VERTEX3`, `EDGE3`) is TORO, anything else is read as g2o (whose reader then names the
//! offending line if it is not g2o either). File names are never looked at.

use std::path::Path;

use graphopt_types::io::{bal, read_file, toro, ReadError};

/// A supported file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Format {
    /// g2o text format: 2D and 3D types, landmarks, priors, `PARAMS_*`, `FIX`.
    G2o,
    /// TORO pose graphs (`VERTEX2`/`EDGE2`, `VERTEX3`/`EDGE3`), read into the g2o types.
    Toro,
    /// Bundle Adjustment in the Large (`problem-*.txt`).
    Bal,
}

impl Format {
    /// Every format, in the order detection tries them (g2o, the fallback, last).
    pub const ALL: [Format; 3] = [Format::Bal, Format::Toro, Format::G2o];

    /// The name the command line and the Python package take.
    pub fn as_str(self) -> &'static str {
        match self {
            Format::G2o => "g2o",
            Format::Toro => "toro",
            Format::Bal => "bal",
        }
    }

    /// Whether `head` (the start of the decompressed text) is in this format.
    pub fn matches(self, head: &[u8]) -> bool {
        match self {
            Format::Bal => bal::looks_like_bal(head),
            Format::Toro => toro::looks_like_toro(head),
            Format::G2o => true,
        }
    }

    /// The format of `bytes` (decompressed text): the first of [`Format::ALL`] that matches.
    pub fn detect(bytes: &[u8]) -> Format {
        let head = &bytes[..bytes.len().min(HEAD_BYTES)];
        Self::ALL
            .into_iter()
            .find(|f| f.matches(head))
            .unwrap_or(Format::G2o)
    }
}

/// How much of a file detection looks at.
pub const HEAD_BYTES: usize = 4096;

impl std::fmt::Display for Format {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for Format {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|f| f.as_str().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| format!("unknown format '{s}': expected g2o, toro or bal"))
    }
}

/// The decompressed bytes of `path` and their format (`format`, or detected).
pub fn load(path: &Path, format: Option<Format>) -> Result<(Vec<u8>, Format), ReadError> {
    let bytes = read_file(path)?;
    let format = format.unwrap_or_else(|| Format::detect(&bytes));
    Ok((bytes, format))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detects_by_content() {
        assert_eq!(Format::detect(b"# BAL\n3 4 5\n0 0 1 2\n"), Format::Bal);
        assert_eq!(Format::detect(b"VERTEX2 0 0 0 0\n"), Format::Toro);
        assert_eq!(Format::detect(b"\nEDGE3 0 1 0 0 0 0 0 0"), Format::Toro);
        assert_eq!(Format::detect(b"VERTEX_SE2 0 0 0 0\n"), Format::G2o);
        assert_eq!(Format::detect(b""), Format::G2o);
        assert_eq!("BAL".parse::<Format>(), Ok(Format::Bal));
        assert!("xml".parse::<Format>().is_err());
    }
}
