"""graphopt: least-squares optimization on graphs (pose-graph SLAM, landmarks, bundle
adjustment), in Rust, with NumPy arrays.

    >>> import graphopt
    >>> p = graphopt.read("input_M3500_g2o.g2o")     # g2o, TORO or BAL; plain or gzip
    >>> s = p.optimize()                              # the command line's defaults
    >>> ids, poses = p.estimates("se2")               # (n,), (n, 3): x, y, theta
    >>> p.write("out.g2o")

The same library decides what ``graphopt optimize`` decides (format, gauge, solver, guess,
robust kernels), so the command line and this package give bit-identical results.
"""

from ._graphopt import (
    GraphoptError,
    InputError,
    OptimizationError,
    ParseError,
    Problem,
    Summary,
    parse,
    read,
    simulate,
)

__all__ = [
    "GraphoptError",
    "InputError",
    "OptimizationError",
    "ParseError",
    "Problem",
    "Summary",
    "parse",
    "read",
    "simulate",
]
__version__ = "0.1.0"
