"""Type stubs of graphopt (the extension module graphopt._graphopt)."""

import os
from typing import Dict, List, Literal, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

VertexKind = Literal["se2", "xy", "se3", "se3_tq", "xyz", "se3_expmap", "camera"]
EdgeKind = Literal[
    "se2", "se2_xy", "se2_prior", "se3", "se3_prior", "se3_xyz", "xyz", "se3_expmap",
    "project_uv", "project_uvu", "bal",
]
ArrayLike = npt.ArrayLike
PathLike = Union[str, "os.PathLike[str]"]

class GraphoptError(Exception):
    """Base class of graphopt's errors."""

class ParseError(GraphoptError):
    """A file could not be parsed."""
    file: str
    line: int
    column: int
    token: str
    expected: str

class OptimizationError(GraphoptError):
    """The optimization, the initial guess or the marginals failed."""

class InputError(GraphoptError):
    """An id, option or array does not fit the problem."""

class Summary:
    """What one optimization run did."""
    initial_chi2: float
    final_chi2: float
    initial_robust_chi2: float
    final_robust_chi2: float
    iterations: int
    stop_reason: str
    seconds: float
    algorithm: str
    solver: str
    solver_details: str
    unknowns: int
    gauge_fixed: Optional[int]
    start: str
    file_chi2: float
    start_chi2: float
    start_seconds: float
    guess_vertices: int
    robust_edges: int
    per_iteration: List[Dict[str, Union[int, float, bool]]]
    phase_seconds: Dict[str, float]
    rejected_edges: List[List[int]]

class Problem:
    """A graph (or BAL problem) with its ids, optimized in place."""
    def __init__(self) -> None:
        """An empty graph, built with add_vertex and add_edge (written as g2o)."""
    format: str
    @property
    def name(self) -> str: ...
    @property
    def num_vertices(self) -> int: ...
    @property
    def num_edges(self) -> int: ...
    def chi2(self) -> float:
        """chi2 = sum of e' Omega e at the current estimate."""
    def describe(self) -> Dict[str, object]:
        """Counts by type, components, fixed ids, gauge and solver policy, chi2."""
    def optimize(
        self,
        algorithm: Literal["lm", "gn", "dogleg"] = "lm",
        max_iterations: int = 100,
        robust: Optional[str] = None,
        robust_non_sequential: bool = False,
        guess: Optional[str] = "auto",
        solver: Optional[Literal["cholesky", "dense", "pcg", "schur"]] = None,
        precision: Literal["mixed", "double"] = "mixed",
        gauge: Optional[Literal["fix-one", "anchored", "free"]] = None,
        relative_tolerance: Optional[float] = None,
        gradient_tolerance: Optional[float] = None,
        parameter_tolerance: Optional[float] = None,
        lm_schedule: Optional[str] = None,
        fix: Optional[Sequence[int]] = None,
        gnc: Optional[Literal["tls", "gm"]] = None,
    ) -> Summary:
        """Optimize in place with the command line's defaults and policy.

        robust: "NAME[:WIDTH]" (huber, cauchy, ...); guess: "auto" (the command line's
        default: the global initialization when its chi2 is lower than the file's), "none"
        (or None), "global" or "spanning-tree"; tolerances and lm_schedule None: the library's; solver None: Schur complement for
        bundle adjustment, sparse Cholesky otherwise; gauge None: one pose fixed when
        nothing anchors the graph (BAL: free); gnc "tls" or "gm": reject outliers by
        graduated non-convexity (odometry known inliers, no width to tune; excludes robust;
        guess "auto" keeps the file's estimate), the rejected edges in Summary.rejected_edges."""
    def write(self, path: PathLike) -> int:
        """Write in the problem's format, atomically; returns edges not written."""
    def to_text(self) -> str: ...
    def estimates(self, kind: VertexKind) -> Tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
        """(ids, values): se2 (n, 3); xy (n, 2); se3 (n, 4, 4); se3_tq (n, 7) x y z qx qy qz qw;
        xyz (n, 3); se3_expmap (n, 4, 4); camera (n, 9)."""
    def set_estimates(self, kind: VertexKind, values: ArrayLike, ids: Optional[Sequence[int]] = None) -> None: ...
    def add_vertex(self, kind: VertexKind, id: int, estimate: ArrayLike, fixed: bool = False) -> None: ...
    def fix(self, ids: Sequence[int], fixed: bool = True) -> None: ...
    def is_fixed(self, id: int) -> bool: ...
    def add_edge(
        self,
        kind: EdgeKind,
        ids: Sequence[int],
        measurement: ArrayLike,
        information: Optional[ArrayLike] = None,
        camera: Optional[Tuple[float, float, float, float]] = None,
    ) -> None: ...
    def marginals(self, ids: Sequence[int]) -> Dict[int, npt.NDArray[np.float64]]:
        """Covariance blocks in each vertex's tangent (oplus) coordinates."""

def read(path: PathLike, format: Optional[Literal["g2o", "toro", "bal"]] = None,
         create_missing_vertices: bool = False, repair_information: bool = False) -> Problem:
    """Read a file in any supported format (detected by content; plain or gzip).
    repair_information: replace information matrices that are not positive definite by the
    nearest positive-definite ones instead of raising ParseError."""

def parse(text: str, format: Optional[Literal["g2o", "toro", "bal"]] = None, name: str = "<text>") -> Problem:
    """Parse text in any supported format."""

def simulate(world: Literal["2d", "sphere", "grid"] = "sphere", seed: int = 0) -> Problem:
    """A simulated world with noisy measurements (as `graphopt simulate` writes)."""
