"""Shared helpers: where the datasets and the command-line binary are."""

import os
import pathlib

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]


def datasets_dir() -> pathlib.Path:
    return pathlib.Path(os.environ.get("GRAPHOPT_DATASETS", REPO.parent / "shared" / "datasets"))


def dataset(name: str) -> pathlib.Path:
    """A shared dataset, or a visible skip when the folder is absent."""
    path = datasets_dir() / name
    if not path.exists():
        pytest.skip(f"SKIPPED: dataset {path} not found (set GRAPHOPT_DATASETS)")
    return path


def cli() -> pathlib.Path:
    """The graphopt binary: $GRAPHOPT_CLI, else target/release or target/debug of this repo."""
    env = os.environ.get("GRAPHOPT_CLI")
    candidates = [pathlib.Path(env)] if env else []
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    candidates += [target / "release" / "graphopt", target / "debug" / "graphopt"]
    for c in candidates:
        if c.exists():
            return c
    pytest.skip("SKIPPED: no graphopt binary (set GRAPHOPT_CLI or run cargo build)")
