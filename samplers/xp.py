"""The array namespace a sampler is written against, so its arithmetic runs on numpy and Dr.Jit.

A sampler's ``_sample(xp, pixel, index, dim)`` receives one of these namespaces and
uint32 arrays of its kind: numpy ``uint32`` arrays in the in-repo tracer, Dr.Jit
``UInt32`` arrays (``drjit.llvm``/``drjit.cuda``, traced into Mitsuba's kernels) in the
Mitsuba bridge.  Written with Python operators on those arrays (``^ & | << >> * + -``,
comparisons) plus the namespace's functions below, the same code gives the same bits on
both.  This module is public API: samplers outside this package use it unchanged.

Rules (what keeps a sampler traceable by Dr.Jit):

* no Python ``if``/``for`` on array *values* (use :meth:`where`), no ``.item()``, no numpy
  functions called on the arrays themselves (``np.sin(u)``) -- only on constant tables;
* constants as Python ints; a constant that must stay a kernel input rather than be
  baked into the code (the seed) goes through :meth:`opaque`;
* tables are numpy arrays read with :meth:`gather` (uploaded once per table on Dr.Jit);
* integer division by a Python-int constant only (:meth:`div`, :meth:`mod`); per-lane
  divisors via :func:`magic_divisor` tables and :func:`udiv_magic`;
* the result is :meth:`to_float` of a uint32 (its top 24 bits: exact float32 in [0, 1)).

``dim`` is a Python int in the tracer and may be a per-lane ``UInt32`` in the bridge
(a Dr.Jit loop variable); code that branches on ``isinstance(dim, int)`` must give the
same values on both paths.

==============================  ================================================
``asuint(x, like=None)``        cast to a uint32 array
``where(cond, a, b)``           lane-wise select
``gather(table, index)``        ``table[index]`` for a constant numpy table
``to_float(u)``                 top 24 bits of uint32 -> float32 in [0, 1)
``opaque(value)``               a scalar constant as a one-lane array
``div(a, b)`` / ``mod(a, b)``   by a positive Python-int constant
``mulhi(a, b)``                 high 32 bits of the 64-bit product
``minimum``, ``maximum``        lane-wise
``to_u64``, ``to_u32``          widen / truncate
``to_f64``, ``f64_to_u64``      float64 round trips (exact integer estimates)
``from_bool(cond)``             0/1 as uint32
``full_like(x, value)``         a uint32 array of ``value`` shaped like ``x``
``name``                        ``"numpy"`` or ``"drjit"``
==============================  ================================================

:func:`namespace_of` picks the namespace from an array; :data:`NUMPY` is numpy's.

numpy >= 2 is required: with NEP 50 a Python int constant keeps ``uint32``
dtype, and ``uint32 * int`` wraps modulo 2**32 exactly like Dr.Jit does.
"""

from __future__ import annotations

import numpy as np

__all__ = ["NUMPY", "NumpyXP", "DrJitXP", "INV_2_24", "magic_divisor", "udiv_magic", "namespace_of"]

INV_2_24 = 1.0 / 16777216.0


class NumpyXP:
    """numpy implementation of the shim."""

    name = "numpy"

    @staticmethod
    def asuint(x, like=None):
        """Cast to a uint32 array (broadcast to ``like``'s shape if given)."""
        a = np.asarray(x, dtype=np.uint32) if not isinstance(x, np.ndarray) or x.dtype != np.uint32 else x
        if a.ndim == 0:
            # shape (1,), not 0-d: 0-d arithmetic behaves like numpy scalars and warns on
            # the wrap-around the hashes rely on
            a = a.reshape(1)
        if like is not None and a.shape != np.shape(like):
            a = np.broadcast_to(a, np.shape(like)).copy()
        return a

    @staticmethod
    def where(cond, a, b):
        if isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.dtype == b.dtype and a.dtype.kind == "u":
            # branch-free select: np.where mispredicts on random conditions (~10 ns/lane)
            m = -(np.asarray(cond).astype(a.dtype))
            return b ^ ((a ^ b) & m)
        return np.where(cond, a, b)

    @staticmethod
    def gather(table, index):
        """``table[index]`` for a small constant table (numpy array)."""
        # np.take is ~3x faster than fancy indexing with uint32 indices
        return np.take(np.asarray(table), index)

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

    @staticmethod
    def div(a, b):
        """Unsigned ``a // b`` by a constant ``b > 0`` (per-lane divisors: :func:`udiv_magic`)."""
        return a // _const_divisor(b)

    @staticmethod
    def mod(a, b):
        # ``a - (a // b) * b`` is ~3x faster than numpy's ``%`` on uint32 (libdivide).
        b = _const_divisor(b)
        return a - (a // b) * b

    @staticmethod
    def mulhi(a, b):
        """High 32 bits of the 64-bit product of two uint32 values."""
        return (
            (
                a.astype(np.uint64) * np.uint64(b)
                if not isinstance(b, np.ndarray)
                else a.astype(np.uint64) * b.astype(np.uint64)
            )
            >> np.uint64(32)
        ).astype(np.uint32)

    @staticmethod
    def to_u64(a):
        return np.asarray(a).astype(np.uint64)

    @staticmethod
    def to_u32(a):
        """Truncating cast (uint64 -> low 32 bits, or uint32 unchanged)."""
        return np.asarray(a).astype(np.uint32)

    @staticmethod
    def minimum(a, b):
        return np.minimum(a, b)

    @staticmethod
    def maximum(a, b):
        return np.maximum(a, b)

    @staticmethod
    def to_f64(a):
        return np.asarray(a).astype(np.float64)

    @staticmethod
    def f64_to_u64(a):
        """Truncating float64 -> uint64 cast (non-negative inputs)."""
        return np.asarray(a).astype(np.uint64)

    @staticmethod
    def from_bool(cond):
        """Boolean array -> uint32 0/1."""
        return np.asarray(cond).astype(np.uint32)

    @staticmethod
    def full_like(x, value):
        return np.full(np.shape(x), value, dtype=np.uint32)


class DrJitXP:
    """Dr.Jit implementation of the shim (``drjit.llvm`` or ``drjit.cuda``)."""

    name = "drjit"

    def __init__(self, module):
        import drjit as dr

        self.dr = dr
        self.m = module  # drjit.llvm / drjit.cuda (or their .ad)
        self.UInt32 = module.UInt32
        self.Float = module.Float
        self._tables: dict = {}
        self._opaque: dict = {}

    def asuint(self, x, like=None):
        if isinstance(x, self.UInt32):
            return x
        if isinstance(x, (int, np.integer)):
            return self.UInt32(int(x))
        return self.UInt32(x)

    def where(self, cond, a, b):
        return self.dr.select(cond, a, b)

    def gather(self, table, index):
        """``table[index]``; numpy tables are uploaded once and cached by identity."""
        if isinstance(table, np.ndarray):
            key = id(table)
            hit = self._tables.get(key)
            if hit is None or hit[0] is not table:
                if table.dtype == np.uint64:
                    arr = self.m.UInt64(table)
                elif table.dtype == np.float64:
                    arr = self.m.Float64(table)
                elif table.dtype.kind in "ui":
                    arr = self.UInt32(table.astype(np.uint32))
                else:
                    arr = self.Float(table.astype(np.float32))
                hit = (table, arr)
                self._tables[key] = hit
            table = hit[1]
        return self.dr.gather(type(table), table, index)

    def to_float(self, u):
        return self.Float(u >> 8) * INV_2_24

    def opaque(self, value):
        # One variable per value: two sample() calls traced into one kernel then share
        # every operation on the seed (Dr.Jit's value numbering merges identical ops on
        # the same variables; a fresh opaque variable per call would defeat it).
        value = int(value)
        v = self._opaque.get(value)
        if v is None:
            if len(self._opaque) >= 256:
                self._opaque.clear()
            v = self._opaque[value] = self.dr.opaque(self.UInt32, value)
        return v

    def is_array(self, x):
        return isinstance(x, self.UInt32)

    # Constant divisors only: LLVM turns those into multiplications.  A per-lane divisor
    # is scalarised (one hardware divide per lane) and, in drjit 1.5's LLVM backend, padded
    # lanes of the last SIMD packet divide by 0 (SIGFPE when N is not a multiple of the
    # packet width); :func:`udiv_magic` with precomputed tables avoids both.
    def div(self, a, b):
        return a // _const_divisor(b)

    def mod(self, a, b):
        b = _const_divisor(b)
        return a - (a // b) * b

    def mulhi(self, a, b):
        if isinstance(b, (int, np.integer)):
            b = self.UInt32(int(b))
        return self.dr.mul_hi(a, b)

    def to_u64(self, a):
        return self.m.UInt64(a)

    def to_u32(self, a):
        return self.UInt32(a)

    def minimum(self, a, b):
        return self.dr.minimum(a, b)

    def maximum(self, a, b):
        return self.dr.maximum(a, b)

    def to_f64(self, a):
        return self.m.Float64(a)

    def f64_to_u64(self, a):
        return self.m.UInt64(a)

    def from_bool(self, cond):
        return self.dr.select(cond, self.UInt32(1), self.UInt32(0))

    def full_like(self, x, value):
        return self.dr.full(self.UInt32, int(value), self.dr.width(x))


def _const_divisor(b) -> int:
    if isinstance(b, (int, np.integer)) and not isinstance(b, bool) and b > 0:
        return int(b)
    raise TypeError(
        f"xp.div/xp.mod take a positive int divisor, got {type(b).__name__}; "
        "divide by per-lane values with udiv_magic() and magic_divisor() tables"
    )


def magic_divisor(b: int) -> tuple[int, int]:
    """``(m, l)`` such that :func:`udiv_magic` gives ``q // b`` for every uint32 ``q``.

    ``l = ceil(log2 b)``, ``m = floor(2^32 (2^l - b) / b) + 1`` (both < 2^32): the round-up
    method of division by invariant integers, exact for ``2 <= b < 2^32`` (Granlund &
    Montgomery 1994, sec. 4; Warren, Hacker's Delight, 2nd ed., sec. 10-8).  Build uint32
    tables of ``m`` and ``l`` per divisor and gather them per lane.

    References
    ----------
    .. [1] T. Granlund, P. L. Montgomery, "Division by invariant integers using
       multiplication", PLDI 1994, 61-72.
    """
    b = int(b)
    if not 2 <= b < 2**32:
        raise ValueError(f"magic_divisor needs 2 <= b < 2**32, got {b}")
    ell = (b - 1).bit_length()
    return (2**32 * (2**ell - b)) // b + 1, ell


def udiv_magic(xp, q, m, ell):
    """``q // b`` for uint32 ``q`` and per-lane ``b`` given its :func:`magic_divisor` values.

    ``t = mulhi(q, m)``, ``q // b = (t + ((q - t) >> 1)) >> (l - 1)``; ``(q - t) >> 1`` keeps
    the sum below 2^32 (no 33-bit intermediate).  For ``b = 2`` (``l = 1``, ``m = 1``) the
    shift is 0 and the result is ``q >> 1``.  Three integer ops and one high multiply,
    fully vectorised on both backends.
    """
    t = xp.mulhi(q, m)
    return (t + ((q - t) >> 1)) >> (ell - 1)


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
