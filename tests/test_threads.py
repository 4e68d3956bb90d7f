"""Concurrent solves: twenty solve() calls in threads give, bit for bit, what sequential calls give,
and the process's BLAS thread counts are what they were before."""

import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from threadpoolctl import threadpool_info, threadpool_limits

from cpet import ControlGrid, Problem, solve
from cpet.nlp.slsqp import single_blas_thread


def _problem(a: float) -> Problem:
    # min ∫ x² + u² dt, x' = -a x + u, x(0) = 1, |u| ≤ 1, x(1) = 0.2: a small LQ problem with a target.
    return Problem(states=["x"], controls=["u"], dynamics=lambda t, x, u, p: [-a * x[0] + u[0]], x0=[1.0], T=1.0,
                   control_bounds=(-1.0, 1.0), running_cost=lambda t, x, u, p: x[0] ** 2 + u[0] ** 2,
                   terminal={"x": 0.2}, name=f"lq-{a:g}")


def _blas_threads() -> list:
    return sorted((i["internal_api"], i["filepath"], i["num_threads"]) for i in threadpool_info()
                  if i["user_api"] == "blas")


def test_threaded_solves_are_bit_identical_to_sequential_ones_and_leave_blas_threads_alone():
    # Bit for bit: the sequential solves are the reference; a thread whose SLSQP step ran with a
    # BLAS thread count other than one stopped at another iterate (2.4e-7 away in z).
    problems = [_problem(0.5 + 0.1 * (k % 5)) for k in range(20)]
    grid = ControlGrid(p=4, steps=20)
    before = _blas_threads()
    sequential = [solve(pb, grid, starts="single") for pb in problems]
    with ThreadPoolExecutor(max_workers=20) as pool:
        threaded = list(pool.map(lambda pb: solve(pb, grid, starts="single"), problems))
    assert _blas_threads() == before
    for s, t in zip(sequential, threaded):
        assert s.success and t.success
        assert np.array_equal(t.z, s.z) and t.cost == s.cost
        assert (t.status, t.nit, t.nfev, t.njev) == (s.status, s.nit, s.nfev, s.njev)


def test_overlapping_users_in_worker_threads_see_one_blas_thread_until_the_last_leaves():
    # The interleaving that let concurrent solves compute with two BLAS threads: the main thread
    # has set the count (threadpoolctl then ignores other threads' limits on a pthreads OpenBLAS),
    # worker A enters, worker B enters, A leaves while B is still inside.
    with threadpool_limits(limits=2, user_api="blas"):
        before = _blas_threads()
        a_inside, b_inside, a_left = threading.Event(), threading.Event(), threading.Event()
        seen = {}

        def first():
            with single_blas_thread():
                seen["a"] = _counts()
                a_inside.set()
                b_inside.wait(10)
            a_left.set()

        def second():
            a_inside.wait(10)
            with single_blas_thread():
                b_inside.set()
                a_left.wait(10)
                seen["b after a left"] = _counts()

        workers = [threading.Thread(target=first), threading.Thread(target=second)]
        for w in workers:
            w.start()
        for w in workers:
            w.join(20)
        assert seen and all(set(c) == {1} for c in seen.values()), seen
        assert _blas_threads() == before


def _counts() -> list:
    return [n for _, _, n in _blas_threads()]
