"""Every shipped edge type, built from Python: zero chi2 at the ground truth, and the optimizer
returns there from a perturbed start."""

import numpy as np
import pytest

import graphopt

rng = np.random.default_rng(7)


def rot(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def pose(axis, angle, t):
    m = np.eye(4)
    m[:3, :3] = rot(axis, angle)
    m[:3, 3] = t
    return m


def se2_between(a, b):
    c, s = np.cos(a[2]), np.sin(a[2])
    d = np.array([[c, s], [-s, c]]) @ (np.asarray(b[:2]) - a[:2])
    return [d[0], d[1], np.arctan2(np.sin(b[2] - a[2]), np.cos(b[2] - a[2]))]


def check(p, kinds):
    """chi2 is zero at the truth; from a perturbed start the optimizer gets back."""
    assert p.chi2() < 1e-18, p.chi2()
    truth = {k: p.estimates(k)[1].copy() for k in kinds}
    for k in kinds:
        ids, x = p.estimates(k)
        free = np.array([not p.is_fixed(int(i)) for i in ids])
        if k in ("se3", "se3_expmap"):
            y = x.copy()
            for n in np.flatnonzero(free):
                y[n] = x[n] @ pose([1, 2, 3], 0.02, rng.normal(0, 0.02, 3))
        else:
            y = x + rng.normal(0, 0.02, x.shape) * free[:, None]
        p.set_estimates(k, y)
    assert p.chi2() > 1e-8
    s = p.optimize(max_iterations=50)
    assert s.final_chi2 < 1e-14, (s, s.per_iteration[-1])
    for k in kinds:
        np.testing.assert_allclose(p.estimates(k)[1], truth[k], atol=1e-6)
    return s


def test_se2_odometry_landmarks_and_prior(tmp_path):
    p = graphopt.Problem()
    poses = [np.array([0.0, 0.0, 0.0]), np.array([1.0, 0.2, 0.4]), np.array([1.8, 1.0, 1.2])]
    for i, x in enumerate(poses):
        p.add_vertex("se2", i, x)
    lm = np.array([2.0, -1.0])
    p.add_vertex("xy", 10, lm)
    p.add_edge("se2_prior", [0], poses[0], np.eye(3) * 100)
    for i in range(2):
        p.add_edge("se2", [i, i + 1], se2_between(poses[i], poses[i + 1]), np.eye(3) * 50)
    for i, x in enumerate(poses):
        c, s = np.cos(x[2]), np.sin(x[2])
        z = np.array([[c, s], [-s, c]]) @ (lm - x[:2])
        p.add_edge("se2_xy", [i, 10], z, np.eye(2) * 20)
    s = check(p, ["se2", "xy"])
    assert s.gauge_fixed is None  # the prior anchors it
    p.write(tmp_path / "g.g2o")
    q = graphopt.read(tmp_path / "g.g2o")
    for k in ("se2", "xy"):
        np.testing.assert_array_equal(q.estimates(k)[1], p.estimates(k)[1])
    # The same chi2 to rounding: the file's edge families may be summed in another order (at
    # an optimum of 1e-30 the last bit of that sum moves).
    assert q.chi2() == pytest.approx(p.chi2(), rel=1e-12, abs=1e-300)


def test_se3_odometry_prior_landmarks_and_point_point(tmp_path):
    p = graphopt.Problem()
    ts = [pose([0, 0, 1], 0.0, [0, 0, 0]), pose([1, 0, 1], 0.3, [1, 0.5, 0.2]),
          pose([0, 1, 1], -0.4, [2, 1, 0.5])]
    for i, t in enumerate(ts):
        p.add_vertex("se3", i, t)
    pts = [np.array([1.0, 2.0, 3.0]), np.array([-1.0, 0.5, 2.0])]
    for j, x in enumerate(pts):
        p.add_vertex("xyz", 10 + j, x)
    p.add_edge("se3_prior", [0], ts[0], np.eye(6) * 100)
    for i in range(2):
        p.add_edge("se3", [i, i + 1], np.linalg.inv(ts[i]) @ ts[i + 1], np.eye(6) * 50)
    for i, t in enumerate(ts):
        for j, x in enumerate(pts):
            z = (np.linalg.inv(t) @ np.append(x, 1))[:3]
            p.add_edge("se3_xyz", [i, 10 + j], z, np.eye(3) * 10)
    p.add_edge("xyz", [10, 11], pts[1] - pts[0], np.eye(3) * 10)
    check(p, ["se3", "xyz"])
    p.write(tmp_path / "g.g2o")
    q = graphopt.read(tmp_path / "g.g2o")
    assert abs(q.chi2() - p.chi2()) < 1e-20


def test_expmap_poses_stereo_and_monocular_projections(tmp_path):
    p = graphopt.Problem()
    cams = [pose([0, 1, 0], 0.0, [0, 0, 0]), pose([0, 1, 0], 0.1, [-0.5, 0, 0]),
            pose([1, 1, 0], -0.1, [0.3, 0.2, 0])]
    for i, t in enumerate(cams):
        p.add_vertex("se3_expmap", i, t, fixed=(i == 0))
    f, cx, cy, b = 500.0, 320.0, 240.0, 0.1
    pts = rng.uniform([-1, -1, 4], [1, 1, 6], (12, 3))
    for j, x in enumerate(pts):
        p.add_vertex("xyz", 100 + j, x)
    for i, t in enumerate(cams):
        for j, x in enumerate(pts):
            y = (t @ np.append(x, 1))[:3]
            u, v = f * y[0] / y[2] + cx, f * y[1] / y[2] + cy
            if (i + j) % 2:
                p.add_edge("project_uv", [100 + j, i], [u, v], np.eye(2), camera=(f, cx, cy, b))
            else:
                p.add_edge("project_uvu", [100 + j, i], [u, v, u - f * b / y[2]], np.eye(3),
                           camera=(f, cx, cy, b))
    p.add_edge("se3_expmap", [0, 1], cams[1] @ np.linalg.inv(cams[0]), np.eye(6) * 1e4)
    s = check(p, ["se3_expmap", "xyz"])
    assert s.solver == "schur"  # bundle adjustment: points eliminated
    p.write(tmp_path / "ba.g2o")
    q = graphopt.read(tmp_path / "ba.g2o")
    assert abs(q.chi2() - p.chi2()) < 1e-16


def bal_project(c, x):
    r, t, f, k1, k2 = c[:3], c[3:6], c[6], c[7], c[8]
    a = np.linalg.norm(r)
    y = (rot(r, a) if a > 0 else np.eye(3)) @ x + t
    q = -y[:2] / y[2]
    n = q @ q
    return f * (1 + k1 * n + k2 * n * n) * q


def test_bal_cameras_and_projections():
    p = graphopt.Problem()
    cams = [np.array([0, 0, 0, 0, 0, -5, 400, 0, 0.0]),
            np.array([0.05, -0.1, 0.02, 0.3, 0.1, -5, 420, 0.01, 0.0]),
            np.array([-0.05, 0.1, 0.0, -0.3, 0.0, -5.5, 410, -0.01, 0.0])]
    for i, c in enumerate(cams):
        p.add_vertex("camera", i, c, fixed=(i == 0))
    pts = rng.uniform([-1, -1, -1], [1, 1, 1], (15, 3))
    for j, x in enumerate(pts):
        p.add_vertex("xyz", 10 + j, x, fixed=(j < 3))
    for i, c in enumerate(cams):
        for j, x in enumerate(pts):
            p.add_edge("bal", [i, 10 + j], bal_project(c, x))
    check(p, ["camera", "xyz"])
