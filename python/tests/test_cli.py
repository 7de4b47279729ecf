"""The command line and the package are two faces of one library: on the shared datasets
they write the same bytes and report the same chi2, bit for bit."""

import json
import subprocess

import pytest

import graphopt

from conftest import cli, dataset

DATASETS = [
    "input_INTEL_g2o.g2o",
    "input_M3500_g2o.g2o",
    "sphere2500.g2o",
    "parking-garage.g2o",
    "simulation-pose-landmark.g2o",
    "problem-49-7776-pre.txt",
]


@pytest.mark.parametrize("name", DATASETS)
def test_cli_and_python_give_bit_identical_results(name, tmp_path):
    path = dataset(name)
    exe = cli()
    cli_out, stats = tmp_path / f"cli-{name}", tmp_path / "stats.json"
    subprocess.run([str(exe), "optimize", str(path), "-q", "-o", str(cli_out), "--stats", str(stats)],
                   check=True)
    cli_stats = json.loads(stats.read_text())
    p = graphopt.read(path)
    s = p.optimize()
    py_out = tmp_path / f"py-{name}"
    p.write(py_out)
    assert s.final_chi2 == cli_stats["final_chi2"]
    assert s.initial_chi2 == cli_stats["initial_chi2"]
    assert s.iterations == cli_stats["iterations"]
    assert s.stop_reason == cli_stats["stop_reason"]
    assert [it["chi2"] for it in s.per_iteration] == [it["chi2"] for it in cli_stats["per_iteration"]]
    assert py_out.read_bytes() == cli_out.read_bytes()
