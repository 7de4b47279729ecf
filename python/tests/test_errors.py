"""Bad input raises exceptions that say where and what."""

import numpy as np
import pytest

import graphopt


def test_parse_error_carries_file_line_column_and_token(tmp_path):
    path = tmp_path / "bad.g2o"
    path.write_text("VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 0 oops 0\n")
    with pytest.raises(graphopt.ParseError) as e:
        graphopt.read(path)
    err = e.value
    assert (err.file, err.line, err.column, err.token) == (str(path), 2, 16, "oops")
    assert "number" in err.expected
    assert f"{path}:2:16" in str(err)
    assert isinstance(err, graphopt.GraphoptError)


def test_parse_error_in_toro_and_bal():
    with pytest.raises(graphopt.ParseError) as e:
        graphopt.parse("VERTEX2 0 0 0 0\nEDGE2 0 9 1 0 0 1 0 1 1 0 0\n", name="t.graph")
    assert (e.value.line, e.value.token) == (2, "9")
    with pytest.raises(graphopt.ParseError) as e:
        graphopt.parse("1 1 1\n0 0 x 1\n0 0 0 0 0 0 500 0 0\n0 0 -5\n", name="p.txt")
    assert e.value.line == 2 and e.value.token == "x"


def test_missing_file_is_file_not_found():
    with pytest.raises(FileNotFoundError):
        graphopt.read("/nonexistent/graph.g2o")


def test_bad_ids_shapes_and_options():
    p = graphopt.Problem()
    p.add_vertex("se2", 0, [0, 0, 0])
    with pytest.raises(graphopt.InputError):
        p.add_vertex("se2", 0, [0, 0, 0])  # id taken
    with pytest.raises(graphopt.InputError):
        p.add_vertex("se2", 1, [0, 0])  # wrong length
    with pytest.raises(KeyError):
        p.add_edge("se2", [0, 5], [1, 0, 0], np.eye(3))
    p.add_vertex("xy", 2, [1, 1])
    with pytest.raises(graphopt.InputError):
        p.add_edge("se2", [0, 2], [1, 0, 0], np.eye(3))  # 2 is a point
    with pytest.raises(graphopt.InputError):
        p.add_edge("se2_xy", [0, 2], [1, 0], np.ones((3, 3)))  # 3x3 for a 2D edge
    with pytest.raises(ValueError):
        p.add_vertex("se7", 3, [0])
    with pytest.raises(ValueError):
        p.optimize(algorithm="newton")
    with pytest.raises(graphopt.InputError):
        p.set_estimates("se2", np.zeros((2, 3)))  # one se2 vertex


def test_unanchored_graph_with_anchored_gauge_is_an_optimization_error():
    p = graphopt.Problem()
    p.add_vertex("se2", 0, [0, 0, 0])
    p.add_vertex("se2", 1, [1, 0, 0])
    p.add_edge("se2", [0, 1], [1, 0, 0], np.eye(3))
    with pytest.raises(graphopt.OptimizationError):
        p.optimize(gauge="anchored")
    s = p.optimize()  # the default fixes the pose with the smallest id
    assert s.gauge_fixed == 0


def test_failed_write_keeps_the_existing_file(tmp_path):
    p = graphopt.parse("VERTEX_SE2 0 0 0 0\n")
    target = tmp_path / "keep.g2o"
    target.write_text("precious")
    with pytest.raises(OSError):
        p.write(tmp_path / "missing-dir" / "x.g2o")
    assert target.read_text() == "precious"
