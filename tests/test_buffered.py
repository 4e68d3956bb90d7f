"""BufferedFunction: the buffer interface gives what CasADi's own Python call gives, bit for bit."""

from concurrent.futures import ThreadPoolExecutor

import casadi as ca
import numpy as np
import pytest

from cpet.buffered import BufferedFunction


def _function() -> ca.Function:
    x, d, w = ca.SX.sym("x", 3), ca.SX.sym("data", 2), ca.SX.sym("w", 0)
    F = ca.vertcat(x[0] ** 2 * d[0], ca.sin(x[1]) + d[1], ca.sqrt(x[2]))
    return ca.Function("f", [x, d, w], [F, ca.jacobian(F, x), ca.jacobian(F[0], x[0]), ca.horzcat(x[0], x[2])])


def _reference(fun, *args):
    return tuple(np.asarray(r) for r in fun(*args))


def test_outputs_equal_casadis_call_bit_for_bit_sparse_dense_and_flat():
    fun = _function()
    call = BufferedFunction(fun, flat=(0,))
    for x in ([1.5, -0.3, 2.0], [0.0, 4.0, 1e-300], [2.0, 1.0, -1.0]):   # the last: sqrt(-1) = NaN
        args = (np.array(x), np.array([0.7, -2.0]), np.zeros(0))
        got, ref = call(*args), _reference(fun, *args)
        np.testing.assert_array_equal(got[0], ref[0].reshape(-1))       # flat: the column as a vector
        assert got[0].shape == (3,)
        for g, r in zip(got[1:], ref[1:]):
            assert g.shape == r.shape                                  # the sparse 3×3 Jacobian, a 1×1, a 1×2
            np.testing.assert_array_equal(g, r)


def test_results_are_new_arrays_and_inputs_are_copied():
    call = BufferedFunction(_function(), flat=(0,))
    x = np.array([1.0, 2.0, 3.0])
    first = call(x, [1.0, 0.0], [])[0]
    x[0] = 5.0
    second = call(x, [1.0, 0.0], [])[0]
    assert first[0] == 1.0 and second[0] == 25.0


def test_wrong_input_size_is_an_error_naming_the_input():
    call = BufferedFunction(_function())
    with pytest.raises(ValueError, match="input i1 has 3 entries, the function takes 2"):
        call(np.ones(3), np.ones(3), np.zeros(0))


def test_threads_evaluate_with_their_own_buffers():
    fun = _function()
    call = BufferedFunction(fun, flat=(0,))
    points = [np.array([0.1 * k, 0.2 * k, 1.0 + k]) for k in range(200)]
    data = np.array([0.7, -2.0])
    with ThreadPoolExecutor(max_workers=8) as pool:
        threaded = list(pool.map(lambda x: call(x, data, np.zeros(0))[1], points))
    for x, J in zip(points, threaded):
        np.testing.assert_array_equal(J, _reference(fun, x, data, np.zeros(0))[1])
