"""A tiny array-namespace shim so sampler arithmetic is written once.

Sampler code is written over unsigned 32-bit integer arrays using only Python
operators (``^ & | << >> * + - // %``) plus the three helpers below.  The same
functions then run on numpy ``uint32`` arrays (the in-repo tracer) and on Dr.Jit
``UInt32`` arrays (traced into Mitsuba's kernels by the bridge plugin).

numpy >= 2 is required: with NEP 50 a Python int constant keeps ``uint32``
dtype, and ``uint32 * int`` wraps modulo 2**32 exactly like Dr.Jit does.
"""
from __future__ import annotations

import numpy as np

INV_2_24 = 1.0 / 16777216.0


class NumpyXP:
    """numpy implementation of the shim."""

    name = "numpy"

    @staticmethod
    def asuint(x, like=None):
        """Cast to a uint32 array (broadcast to ``like``'s shape if given)."""
        a = np.asarray(x, dtype=np.uint32) if not isinstance(x, np.ndarray) or x.dtype != np.uint32 else x
        if like is not None and a.shape != np.shape(like):
            a = np.broadcast_to(a, np.shape(like)).copy()
        return a

    @staticmethod
    def where(cond, a, b):
        return np.where(cond, a, b)

    @staticmethod
    def gather(table, index):
        """``table[index]`` for a small constant table (numpy array)."""
        return np.asarray(table)[index]

    @staticmethod
    def to_float(u):
        """Top 24 bits of a uint32 -> float32 in [0, 1), exactly representable."""
        return (u >> 8).astype(np.float32) * np.float32(INV_2_24)

    @staticmethod
    def opaque(value):
        """A scalar constant as a shape-(1,) uint32 array.

        Not a numpy scalar: scalar uint32 arithmetic warns on wrap-around,
        array arithmetic wraps silently (which is what the hashes rely on).
        """
        return np.full(1, value, dtype=np.uint32)

    @staticmethod
    def is_array(x):
        return isinstance(x, np.ndarray)


class DrJitXP:
    """Dr.Jit implementation of the shim (``drjit.llvm`` or ``drjit.cuda``)."""

    name = "drjit"

    def __init__(self, module):
        import drjit as dr

        self.dr = dr
        self.m = module  # drjit.llvm / drjit.cuda (or their .ad)
        self.UInt32 = module.UInt32
        self.Float = module.Float

    def asuint(self, x, like=None):
        if isinstance(x, self.UInt32):
            return x
        if isinstance(x, (int, np.integer)):
            return self.UInt32(int(x))
        return self.UInt32(x)

    def where(self, cond, a, b):
        return self.dr.select(cond, a, b)

    def gather(self, table, index):
        if not isinstance(table, self.UInt32) and not isinstance(table, self.Float):
            tab = np.asarray(table)
            table = self.UInt32(tab.astype(np.uint32)) if tab.dtype.kind in "ui" else self.Float(tab.astype(np.float32))
        return self.dr.gather(type(table), table, index)

    def to_float(self, u):
        return self.Float(u >> 8) * INV_2_24

    def opaque(self, value):
        return self.dr.opaque(self.UInt32, int(value))

    def is_array(self, x):
        return isinstance(x, self.UInt32)


NUMPY = NumpyXP()
_drjit_cache: dict = {}


def namespace_of(x):
    """Return the shim for the array type of ``x`` (numpy or Dr.Jit)."""
    if isinstance(x, (np.ndarray, np.generic, int, list, tuple)):
        return NUMPY
    mod = type(x).__module__  # e.g. 'drjit.llvm' or 'drjit.llvm.ad'
    if mod.startswith("drjit"):
        if mod not in _drjit_cache:
            import importlib

            _drjit_cache[mod] = DrJitXP(importlib.import_module(mod))
        return _drjit_cache[mod]
    return NUMPY
