"""BoundFunction: a CasADi Function evaluated in place gives the Function's own results, to the
bit, and refuses what it cannot bind."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from twosr_mpc.errors import InputError
from twosr_mpc.model.bound import BoundFunction


def _function() -> ca.Function:
    x, a = ca.SX.sym("x", 3), ca.SX.sym("A", 2, 3)
    y = ca.mtimes(a, ca.sin(x))
    return ca.Function("f", [x, a], [y, ca.densify(ca.jacobian(y, x)), ca.sumsqr(a)])


def test_results_equal_the_functions_own_to_the_bit():
    f = _function()
    bound = BoundFunction(f)
    rng = np.random.default_rng(7)
    for _ in range(20):
        x, a = rng.standard_normal(3), rng.standard_normal((2, 3))
        got = bound(x, a)
        want = [np.asarray(r) for r in f(x, a)]
        assert [g.shape for g in got] == [(2,), (2, 3), (1,)]
        assert np.array_equal(got[0], want[0].ravel())
        assert np.array_equal(got[1], want[1])
        assert np.array_equal(got[2], want[2].ravel())


def test_results_are_copies():
    bound = BoundFunction(_function())
    first = bound(np.ones(3), np.ones((2, 3)))[0]
    kept = first.copy()
    bound(np.zeros(3), np.zeros((2, 3)))
    assert np.array_equal(first, kept)


def test_refuses_a_sparse_output_and_wrong_arguments():
    x = ca.SX.sym("x", 3)
    sparse = ca.Function("g", [x], [ca.jacobian(ca.sin(x), x)])  # diagonal: structurally sparse
    with pytest.raises(InputError, match="output 0 is not dense"):
        BoundFunction(sparse)
    bound = BoundFunction(_function())
    with pytest.raises(InputError, match="takes 2 arguments, got 1"):
        bound(np.ones(3))
    with pytest.raises(InputError, match="an argument of 4 numbers where 3 are expected"):
        bound(np.ones(4), np.ones((2, 3)))


def test_a_copy_is_bound_to_its_own_buffers():
    """A copied BoundFunction (as in a deep copy of a filter) evaluates on what it is given,
    not on the original's buffers, and leaves the original's results alone."""
    import copy

    f = _function()
    bound = BoundFunction(f)
    x, a = np.array([0.1, 0.2, 0.3]), np.arange(6.0).reshape(2, 3)
    for twin in (copy.copy(bound), copy.deepcopy(bound)):
        bound(np.zeros(3), np.zeros((2, 3)))
        got = twin(x, a)
        assert np.array_equal(got[0], np.asarray(f(x, a)[0]).ravel())
        assert np.array_equal(bound(x, a)[0], got[0])
