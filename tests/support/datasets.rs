//! The shared datasets the integration tests read: `$GRAPHOPT_DATASETS`, or `../shared/datasets`
//! beside the project; a missing file is a visible `SKIPPED` line, never a failure.

use std::path::{Path, PathBuf};

/// The dataset `name`, or `None` (after saying SKIPPED) when it is not there.
pub fn dataset(name: &str) -> Option<PathBuf> {
    let dir = std::env::var("GRAPHOPT_DATASETS")
        .map(PathBuf::from)
        .unwrap_or_else(|_| Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/datasets"));
    let p = dir.join(name);
    if p.exists() {
        Some(p)
    } else {
        eprintln!(
            "SKIPPED: dataset {} not found (set GRAPHOPT_DATASETS)",
            p.display()
        );
        None
    }
}
