"""A CasADi Function called on numpy arrays through its buffer interface.

``fun(z, data, w)`` from Python converts every argument to a DM and every result back: 40–160 µs
per call on top of the evaluation itself, a quarter to a half of a value-and-Jacobian call on the
zoo's problems (``benchmarks/gradient_cost.py``), and an SLSQP solve makes one such call per
iterate, thousands per solve.  ``Function.buffer()`` evaluates into arrays bound once instead; the
numbers are the same bit for bit.

Each thread gets its own buffers (a buffer holds the Function's work memory): solves running
concurrently in threads evaluate the same compiled structure without sharing them.  A thread that
takes turns with another (``cpet.turns``) lets it run during the evaluation.
"""

from __future__ import annotations

import threading

import casadi as ca
import numpy as np

from .turns import evaluating

__all__ = ["BufferedFunction"]


class BufferedFunction:
    """``fun`` evaluated on dense float vectors, returning dense numpy arrays.

    ``BufferedFunction(fun, flat)(*args)`` equals ``tuple(np.asarray(r) for r in fun(*args))``, the
    outputs numbered in ``flat`` flattened to vectors; each result is a new array the caller may keep.
    """

    def __init__(self, fun: ca.Function, flat: tuple = ()):
        self.fun = fun
        self._local = threading.local()
        self._outputs = [_Output(fun.sparsity_out(i), i in flat) for i in range(fun.n_out())]

    def __call__(self, *args) -> tuple[np.ndarray, ...]:
        buf, trigger, ins, outs = self._buffers()
        for i, (bound, value) in enumerate(zip(ins, args)):
            flat = np.ravel(value)
            if flat.size != bound.size:
                raise ValueError(f"{self.fun.name()}: input {self.fun.name_in(i)} has {flat.size} entries, "
                                 f"the function takes {bound.size}.")
            bound[:] = flat
        with evaluating():
            trigger()
        if buf.ret() != 0:
            raise RuntimeError(f"{self.fun.name()}: evaluation failed (CasADi return code {buf.ret()}).")
        return tuple(o.dense(raw) for o, raw in zip(self._outputs, outs))

    def _buffers(self):
        bound = getattr(self._local, "bound", None)
        if bound is None:
            buf, trigger = self.fun.buffer()
            ins = [np.zeros(self.fun.nnz_in(i)) for i in range(self.fun.n_in())]
            outs = [np.zeros(self.fun.nnz_out(i)) for i in range(self.fun.n_out())]
            for i, a in enumerate(ins):
                buf.set_arg(i, memoryview(a))
            for i, a in enumerate(outs):
                buf.set_res(i, memoryview(a))
            bound = self._local.bound = (buf, trigger, ins, outs)
        return bound


class _Output:
    """How one output's nonzeros become a dense array: CasADi stores them column by column."""

    def __init__(self, sp: ca.Sparsity, flat: bool):
        self.matrix = (sp.size1(), sp.size2())
        self.shape = (sp.numel(),) if flat else self.matrix
        self.dense_pattern = sp.is_dense()
        rows, cols = sp.get_triplet()
        self.index = (np.asarray(rows, dtype=int), np.asarray(cols, dtype=int))

    def dense(self, raw: np.ndarray) -> np.ndarray:
        if self.dense_pattern:
            out = raw.reshape(self.matrix, order="F")
        else:
            out = np.zeros(self.matrix)
            out[self.index] = raw
        return out.reshape(self.shape, order="F").copy()
