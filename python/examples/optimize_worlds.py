"""Optimize M3500 (a 2D pose graph) and a simulated 3D sphere, and plot before and after
when matplotlib is installed.

    python python/examples/optimize_worlds.py [path/to/input_M3500_g2o.g2o]

Without an argument, M3500 is looked for in $GRAPHOPT_DATASETS or ../shared/datasets.
"""

import os
import pathlib
import sys

import graphopt


def m3500_path():
    if len(sys.argv) > 1:
        return pathlib.Path(sys.argv[1])
    here = pathlib.Path(__file__).resolve().parents[2]
    folder = pathlib.Path(os.environ.get("GRAPHOPT_DATASETS", here.parent / "shared" / "datasets"))
    return folder / "input_M3500_g2o.g2o"


def positions(problem, kind):
    _, x = problem.estimates(kind)
    return x[:, :3, 3] if kind == "se3" else x[:, :2]


def run(name, problem, kind):
    before = positions(problem, kind).copy()
    s = problem.optimize()
    print(f"{name}: {s.stop_reason} after {s.iterations} iterations, "
          f"chi2 {s.initial_chi2:.6g} -> {s.final_chi2:.6g} in {s.seconds:.3f} s ({s.solver})")
    return before, positions(problem, kind)


def main():
    results = []
    path = m3500_path()
    if path.exists():
        results.append(("M3500", *run("M3500", graphopt.read(path), "se2")))
    else:
        print(f"M3500 not found at {path}: skipping it (pass its path as the argument)")
    results.append(("simulated sphere", *run("sphere", graphopt.simulate("sphere", seed=1), "se3")))
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: no plot (pip install matplotlib)")
        return
    fig, axes = plt.subplots(1, len(results), figsize=(6 * len(results), 6))
    axes = [axes] if len(results) == 1 else axes
    for ax, (name, before, after) in zip(axes, results):
        ax.plot(before[:, 0], before[:, 1], lw=0.5, color="tab:red", label="before")
        ax.plot(after[:, 0], after[:, 1], lw=0.5, color="tab:blue", label="after")
        ax.set_title(name)
        ax.set_aspect("equal")
        ax.legend()
    out = pathlib.Path("graphopt-worlds.png")
    fig.savefig(out, dpi=120)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
