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


def test_gnc_rejects_the_false_closures_like_the_cli(tmp_path):
    """`optimize(gnc="tls")` finds the false closures the simulator recorded, and reports the
    same rejected edges and chi2 as `graphopt optimize --gnc`."""
    exe = cli()
    world, truth, stats = tmp_path / "w.g2o", tmp_path / "t.g2o", tmp_path / "s.json"
    subprocess.run([str(exe), "simulate", "2d", "--poses", "400", "--seed", "3", "--outliers", "0.2",
                    "-o", str(world), "--ground-truth", str(truth)], check=True)
    false = {tuple(sorted(map(int, line.split()[2:4])))
             for line in truth.read_text().splitlines() if line.startswith("# FALSE_EDGE")}
    assert len(false) > 5
    p = graphopt.read(world)
    s = p.optimize(gnc="tls")
    rejected = {tuple(sorted(e)) for e in s.rejected_edges}
    assert len(rejected & false) >= 0.98 * len(false)
    assert len(rejected & false) >= 0.98 * len(rejected)
    subprocess.run([str(exe), "optimize", str(world), "-q", "--gnc", "--stats", str(stats)], check=True)
    cli_stats = json.loads(stats.read_text())
    assert s.final_chi2 == cli_stats["final_chi2"]
    assert sorted(map(list, s.rejected_edges)) == sorted(cli_stats["rejected_edge_ids"])
    with pytest.raises(graphopt.GraphoptError):
        graphopt.read(world).optimize(gnc="tls", robust="cauchy")
