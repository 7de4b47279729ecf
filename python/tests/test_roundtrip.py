"""Estimates as NumPy arrays, and files, round-trip."""

import numpy as np
import pytest

import graphopt

SE2_TEXT = """\
VERTEX_SE2 10 0 0 0
VERTEX_SE2 11 1 0 0.5
VERTEX_XY 20 2 3
FIX 10
EDGE_SE2 10 11 1 0 0.5 100 0 0 100 0 100
EDGE_SE2_XY 11 20 1 2 10 0 10
"""


def test_se2_estimates_round_trip_through_numpy_and_files(tmp_path):
    p = graphopt.parse(SE2_TEXT)
    ids, x = p.estimates("se2")
    assert ids.tolist() == [10, 11]
    assert x.shape == (2, 3) and x.dtype == np.float64
    np.testing.assert_array_equal(x[1], [1.0, 0.0, 0.5])
    pids, pts = p.estimates("xy")
    assert pids.tolist() == [20] and pts.shape == (1, 2)
    new = x + [[0, 0, 0], [0.25, -0.5, 0.125]]
    p.set_estimates("se2", new)
    np.testing.assert_array_equal(p.estimates("se2")[1], new)
    p.set_estimates("xy", [[7.0, 8.0]], ids=[20])
    out = tmp_path / "g.g2o"
    p.write(out)
    q = graphopt.read(out)
    np.testing.assert_array_equal(q.estimates("se2")[1], new)
    np.testing.assert_array_equal(q.estimates("xy")[1], [[7.0, 8.0]])
    assert q.is_fixed(10) and not q.is_fixed(11)
    assert q.chi2() == p.chi2()


def test_se3_as_matrices_and_as_tq_agree(tmp_path):
    p = graphopt.Problem()
    c, s = np.cos(0.3), np.sin(0.3)
    pose = np.array([[c, -s, 0, 1], [s, c, 0, 2], [0, 0, 1, 3], [0, 0, 0, 1.0]])
    p.add_vertex("se3", 0, np.eye(4), fixed=True)
    p.add_vertex("se3", 1, pose)
    ids, m = p.estimates("se3")
    assert m.shape == (2, 4, 4)
    np.testing.assert_allclose(m[1], pose, atol=1e-15)
    _, tq = p.estimates("se3_tq")
    np.testing.assert_allclose(tq[1], [1, 2, 3, 0, 0, np.sin(0.15), np.cos(0.15)], atol=1e-15)
    p.set_estimates("se3_tq", tq)
    np.testing.assert_allclose(p.estimates("se3")[1], m, atol=1e-15)
    p.add_edge("se3", [0, 1], pose, np.eye(6))
    p.write(tmp_path / "g.g2o")
    q = graphopt.read(tmp_path / "g.g2o")
    np.testing.assert_allclose(q.estimates("se3")[1], m, atol=1e-15)


def test_toro_and_gzip_are_read_by_content(tmp_path):
    import gzip

    text = "VERTEX2 0 0 0 0\nVERTEX2 1 1.2 0.1 0\nEDGE2 0 1 1 0 0 100 0 100 100 0 0\n"
    path = tmp_path / "toro.g2o"  # the name says nothing
    path.write_bytes(gzip.compress(text.encode()))
    p = graphopt.read(path)
    assert p.format == "toro"
    s = p.optimize()
    assert s.final_chi2 < 1e-12
    p.write(tmp_path / "out.graph")
    assert graphopt.read(tmp_path / "out.graph").format == "toro"
    p.format = "g2o"
    assert p.to_text().startswith("VERTEX_SE2 0")


def test_bal_cameras_are_nine_parameters():
    text = "1 2 2\n0 0 1 -1\n0 1 1 1\n0 0 0 0 0 0 500 0 0\n0 0 -5\n1 1 -5\n"
    p = graphopt.parse(text)
    assert p.format == "bal"
    ids, cams = p.estimates("camera")
    assert ids.tolist() == [0] and cams.shape == (1, 9)
    assert cams[0, 6] == 500.0
    _, pts = p.estimates("xyz")
    assert pts.shape == (2, 3)


def test_summary_has_per_iteration_records():
    p = graphopt.parse(SE2_TEXT)
    p.set_estimates("se2", [[0, 0, 0], [0.5, 0.5, 0.0]])
    s = p.optimize(max_iterations=20, guess="none")  # from the perturbed estimate
    assert s.start == "file" and s.start_chi2 == s.initial_chi2 == s.file_chi2
    assert s.iterations == len(s.per_iteration) >= 1
    assert s.initial_chi2 > s.final_chi2
    assert set(s.per_iteration[0]) == {"iteration", "chi2", "lambda", "seconds", "accepted", "trials"}
    assert s.stop_reason in {"converged", "small_gradient", "small_step", "max_iterations"}
    assert s.gauge_fixed is None  # vertex 10 is fixed by the file
    assert "linearize" in s.phase_seconds


def test_marginals_of_a_chain_are_known():
    # A chain 0 - 1 - 2 of 3D points, 0 fixed, each link with variance 1/4 per axis.
    q = graphopt.Problem()
    for i in range(3):
        q.add_vertex("xyz", i, [float(i), 0.0, 0.0], fixed=(i == 0))
    q.add_edge("xyz", [0, 1], [1, 0, 0], np.eye(3) * 4)
    q.add_edge("xyz", [1, 2], [1, 0, 0], np.eye(3) * 4)
    m = q.marginals([1, 2])
    np.testing.assert_allclose(m[1], np.eye(3) * 0.25, atol=1e-12)
    np.testing.assert_allclose(m[2], np.eye(3) * 0.5, atol=1e-12)


def test_the_default_start_is_the_global_initialization_when_it_is_better():
    p = graphopt.parse(SE2_TEXT)
    p.set_estimates("se2", [[0, 0, 0], [0.5, 0.5, 0.0]])
    s = p.optimize()  # guess="auto", as the command line
    assert s.start == "global" and s.start_chi2 < s.file_chi2
    assert s.final_chi2 < 1e-20
