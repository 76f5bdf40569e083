"""Halton sequences: radical inverses in prime bases, with per-pixel randomizations.

Dimension ``d`` uses the radical inverse in base ``b = prime(d)`` (2, 3, 5, ...).  All
arithmetic is exact unsigned-integer arithmetic on uint32 (and uint64 for one final
scaling) so numpy and Dr.Jit give bit-identical results.

Digits and precision
--------------------
With ``n`` digits the radical inverse is the integer ``R = sum_k e_k b^(n-1-k)`` (``e_k``
the possibly scrambled ``k``-th digit of the index, least significant first) and the
returned value is ``floor(R * 2^32 / b^n) / 2^32`` truncated to 24 bits.

* ``none`` and ``rotation`` use ``n = D_b``, the largest ``n`` with ``b^n <= 2^32``
  (32 digits in base 2, 20 in base 3, ...): the exact radical inverse of
  ``index mod b^D_b``.  Indices past ``b^D_b`` wrap, which is far beyond any sample count
  (``3^20 > 3.4e9``).
* ``permute`` and ``owen`` scramble all ``n`` digits, where ``n`` is the number of base-``b``
  digits of ``spp - 1`` (``D_b`` when ``spp`` is None).  The infinitely many digits below
  them (zeros in the unscrambled expansion, random after scrambling) are drawn as one
  uniform hash value scaled to ``[0, b^-n)``, which has exactly the distribution of the
  scrambled infinite expansion.  Index digits above ``n`` (``index >= b^n >= spp``) are
  folded into that hash: such samples stay uniform and independent but are no longer part
  of the low-discrepancy point set.  So these values depend on ``spp``.

Randomizations (all per pixel, seeded by a hash of (seed, pixel, dim))
---------------------------------------------------------------------
``none``
    The plain radical inverse, identical in every pixel.  ``halton_fixed`` is this mode
    under the lecture's name; ``halton`` with ``randomization="none"`` is the same point
    set (no global-over-the-image Halton is offered: the experiment of interest is the
    regular pattern repeated in every pixel).
``rotation``
    Cranley–Patterson rotation: a random shift added modulo 1, on the 2^-32 grid.
``permute``
    Random digit permutations: digit position ``k`` of dimension ``d`` in a pixel is
    mapped by its own random permutation ``pi_k``.
``owen``
    Owen's nested scrambling: the permutation of digit ``k`` depends on the preceding
    digits ``e_0 .. e_(k-1)`` (hash chain), i.e. a random permutation per node of the
    ``b``-ary digit tree.

Permutations are drawn uniformly from the affine group of Z_b,
``pi(x) = (a x + c) mod b`` with ``a in [1, b)`` and ``c in [0, b)``.  For prime ``b`` this
group is sharply 2-transitive: a single point is uniform and a pair of distinct digits is
mapped to a uniformly random pair of distinct digits.  Owen's variance formula for scrambled
nets depends only on these one- and two-point laws, so the variance equals that of fully
random permutations (Matoušek 1998); for b <= 3 the affine group is the whole symmetric
group.

Dimensions past the prime table
-------------------------------
``max_dims = 1000`` primes (up to 7919).  Dimensions ``>= 1000`` return independent uniform
values (the ``random`` sampler's hash with a different salt): defined, uniform and
uncorrelated, but not low-discrepancy.

References
----------
.. [1] J. H. Halton, "On the efficiency of certain quasi-random sequences of points in
   evaluating multi-dimensional integrals", Numer. Math. 2 (1960) 84-90.
.. [2] R. Cranley, T. N. L. Patterson, "Randomization of number theoretic methods for
   multiple integration", SIAM J. Numer. Anal. 13(6) (1976) 904-914.
.. [3] A. B. Owen, "Randomly permuted (t,m,s)-nets and (t,s)-sequences", in Monte Carlo and
   Quasi-Monte Carlo Methods in Scientific Computing, Springer (1995) 299-317.
.. [4] J. Matoušek, "On the L2-discrepancy for anchored boxes", J. Complexity 14 (1998)
   527-556 (random linear digit scrambling).
.. [5] M. Pharr, W. Jakob, G. Humphreys, "Physically Based Rendering", 4th ed., sec. 8.6
   (Halton sampler, digit permutations, Owen scrambling).
"""

from __future__ import annotations

import numpy as np

from ._hash import hash3, hash4, mix32, reverse_bits32
from .base import Sampler, SamplerError, SamplerFacts, register
from .theory import deterministic_rates, rqmc_rates
from .xp import magic_divisor, udiv_magic

N_PRIMES = 1000


def first_primes(n: int) -> np.ndarray:
    """The first ``n`` primes (sieve of Eratosthenes), uint32."""
    limit = max(16, int(n * (np.log(n + 1) + np.log(np.log(n + 2)) + 2)))
    sieve = np.ones(limit, dtype=bool)
    sieve[:2] = False
    for p in range(2, int(limit**0.5) + 1):
        if sieve[p]:
            sieve[p * p :: p] = False
    return np.flatnonzero(sieve)[:n].astype(np.uint32)


PRIMES = first_primes(N_PRIMES)


def max_digits(b: int) -> int:
    """Largest ``n`` with ``b**n <= 2**32``."""
    n = 0
    while b ** (n + 1) <= 2**32:
        n += 1
    return n


def digits_for(b: int, count: int) -> int:
    """Number of base-``b`` digits of ``count - 1`` (at least 1), capped at :func:`max_digits`."""
    n, v = 1, b
    while v < count and n < max_digits(b):
        n += 1
        v *= b
    return n


_PAD_SALT = 0xA511E9B3
_ROT_SALT = 0x68E31DA4
_SCR_SALT = 0xB5297A4D
_DIGIT_SALT = 0x1B56C4E9
_GOLD = 0x9E3779B9


def udiv_scaled(xp, num64, den64, inv):
    """Exact ``num64 // den64`` (uint64, quotient < 2^32) from a float64 estimate.

    ``inv = 1 / den`` in float64: the estimate is off by at most one (|error| < 2^-20), and
    one integer correction step each way makes it exact.  Avoids per-lane 64-bit division.
    """
    q = xp.f64_to_u64(xp.to_f64(num64) * inv)
    rem = num64 - q * den64  # wraps to >= 2^63 if q is one too large
    neg = (rem >> 63) == 1
    q = xp.where(neg, q - 1, q)
    rem = xp.where(neg, rem + den64, rem)
    q = xp.where(rem >= den64, q + 1, q)
    return xp.to_u32(q)


def _prefix_digits(b: int, n: int, lanes: int) -> int:
    """Digits to tabulate per residue for ``lanes`` indices of one pixel (0: not worth it).

    The table has ``b^K <= lanes / 2`` entries; built level by level it costs about
    ``2 b^K`` digit steps, at most one per lane, and saves ``K`` per lane.
    """
    K, bK = 0, b
    while K < n and bK * 2 <= lanes:
        K, bK = K + 1, bK * b
    return K if K >= 2 else 0


_MAGIC = [magic_divisor(int(b)) for b in PRIMES]
MAGIC_M = np.array([m for m, _ in _MAGIC], dtype=np.uint32)
MAGIC_L = np.array([l_ for _, l_ in _MAGIC], dtype=np.uint32)


class _Tables:
    """Per-dimension constants for a digit count rule (numpy arrays, gathered by dim)."""

    def __init__(self, ndigits):
        self.base = PRIMES.copy()
        self.ndig = np.array([ndigits(int(b)) for b in PRIMES], dtype=np.uint32)
        self.w0 = np.array([int(b) ** (int(n) - 1) for b, n in zip(PRIMES, self.ndig)], dtype=np.uint32)
        self.bpow = np.array([int(b) ** int(n) for b, n in zip(PRIMES, self.ndig)], dtype=np.uint64)
        self.inv_bpow = 1.0 / self.bpow.astype(np.float64)
        self.kmax = int(self.ndig.max())


_FULL = _Tables(max_digits)


@register("halton")
class HaltonSampler(Sampler):
    """Halton sequence with per-pixel randomization (see module docstring).

    Parameters
    ----------
    seed : int
        Seed of the randomization.
    spp : int, optional
        Samples per pixel; sets the number of scrambled digits for ``permute``/``owen``.
    randomization : {"owen", "permute", "rotation", "none"}
        Default ``"owen"``.

    References
    ----------
    .. [1] J. H. Halton, Numer. Math. 2 (1960) 84-90.
    .. [2] A. B. Owen, "Randomly permuted (t,m,s)-nets and (t,s)-sequences" (1995).
    .. [3] M. Pharr, W. Jakob, G. Humphreys, PBR 4th ed., sec. 8.6.
    """

    param_names = ("randomization",)
    randomizations = ("none", "rotation", "permute", "owen")
    default_randomization = "owen"
    max_dims = N_PRIMES
    # class-level facts are those of the default randomization; instances and
    # facts_for() take them from RANDOMIZATION_FACTS
    nested = False
    randomized = True

    #: (nested, randomized, MSE rates) per randomization.  ``permute``/``owen`` scramble
    #: the digits of ``spp - 1`` (values depend on spp): not nested.
    RANDOMIZATION_FACTS = {
        "none": (True, False, deterministic_rates("unrandomized Halton points (Halton 1960)")),
        "rotation": (True, True, rqmc_rates("Cranley-Patterson rotation of Halton points (Cranley & Patterson 1976)")),
        "permute": (
            False,
            True,
            rqmc_rates(
                "independent random permutations of each digit position (random digit scrambling, "
                "Matoušek 1998; pbrt-v4 sec. 8.6.2); Braaten & Weller's (1979) permutations are one "
                "fixed deterministic choice, not this randomization"
            ),
        ),
        "owen": (
            False,
            True,
            rqmc_rates(
                "Owen-scrambled Halton (Owen 2017): variance o(1/N); the N^-3 of scrambled nets needs "
                "N = b^m in one base, which Halton's mixed bases never share, so the steep end is about "
                "N^-2"
            ),
        ),
    }
    mse_rates = RANDOMIZATION_FACTS["owen"][2]

    @classmethod
    def _randomization(cls, params) -> str:
        r = params.get("randomization", cls.default_randomization)
        if r not in cls.randomizations:
            raise SamplerError(
                f"sampler {cls.name!r}: unknown randomization {r!r}",
                key="randomization",
                allowed=", ".join(cls.randomizations),
            )
        return r

    @classmethod
    def facts_for(cls, params):
        nested, randomized, rates = cls.RANDOMIZATION_FACTS[cls._randomization(params)]
        return SamplerFacts(nested=nested, randomized=randomized, mse_rates=dict(rates))

    def __init__(self, seed=0, spp=None, randomization="owen", **params):
        randomization = self._randomization({"randomization": randomization})
        super().__init__(seed=seed, spp=spp, **params)
        if "randomization" in self.param_names:
            self.params["randomization"] = randomization
        self.randomization = randomization
        self.nested, self.randomized, self.mse_rates = self.RANDOMIZATION_FACTS[randomization]
        if randomization in ("permute", "owen") and spp is not None:
            self._tab = _Tables(lambda b: digits_for(b, spp))
        else:
            self._tab = _FULL

    # ------------------------------------------------------------------
    def _sample(self, xp, pixel, index, dim):
        seed = xp.opaque(self.seed)
        if isinstance(dim, int):
            if dim >= self.max_dims:
                return xp.to_float(hash4(seed ^ _PAD_SALT, xp.asuint(dim), pixel, index))
            t = self._tab
            return xp.to_float(
                self._halton(
                    xp,
                    seed,
                    pixel,
                    index,
                    dim,
                    int(t.base[dim]),
                    int(t.ndig[dim]),
                    int(t.w0[dim]),
                    int(t.bpow[dim]),
                    None,
                    int(t.ndig[dim]),
                )
            )
        # per-lane dimensions (Dr.Jit bridge, or numpy with a dim array)
        d = xp.asuint(dim)
        inside = d < self.max_dims
        dc = xp.minimum(d, self.max_dims - 1)
        t = self._tab
        b = xp.gather(t.base, dc)
        nd = xp.gather(t.ndig, dc)
        kmax = t.kmax
        if xp.name == "numpy" and d.size:
            kmax = int(t.ndig[np.minimum(d, self.max_dims - 1)].max())  # fewer masked iterations
        lanes = (nd, xp.gather(MAGIC_M, dc), xp.gather(MAGIC_L, dc), xp.gather(t.inv_bpow, dc))
        u = self._halton(xp, seed, pixel, index, d, b, nd, None, xp.gather(t.bpow, dc), lanes, kmax)
        pad = hash4(seed ^ _PAD_SALT, d, pixel, index)
        return xp.to_float(xp.where(inside, u, pad))

    def _halton(self, xp, seed, pixel, index, dim, b, n, w, bpow, nmask, kmax):
        """uint32 fixed-point randomized radical inverse (``nmask``: per-lane digit counts or None)."""
        mode = self.randomization
        scalar = nmask is None
        if scalar:

            def div(a):
                return xp.div(a, b)
        else:
            _, mm, ml, inv = nmask

            def div(a):
                return udiv_magic(xp, a, mm, ml)

        if scalar and b == 2 and mode in ("none", "rotation"):
            # n = 32 in base 2: the radical inverse is the bit reversal of the index.
            u = reverse_bits32(index)
        elif scalar and b == 2 and xp.name == "numpy":
            u = self._base2_scrambled(xp, seed, pixel, index, dim, n)
        else:
            q = index
            R = xp.full_like(index, 0)
            if mode == "permute" or mode == "owen":
                s0 = hash3(seed ^ _SCR_SALT, xp.asuint(dim) if scalar else dim, pixel)
                s = s0
                b1 = b - 1
                bb1 = b * b1
            if not scalar and xp.name == "drjit":
                # a symbolic loop that runs each lane's own n digits: in a renderer all lanes
                # of a call share the dimension, so dims past the first few (1-2 digits at
                # usual spp) skip the masked iterations of the unrolled loop (kmax = 6 at spp 64)
                q, R, s = self._digits_drjit(
                    xp,
                    mode,
                    b,
                    nmask[0],
                    div,
                    q,
                    R,
                    s0 if mode in ("permute", "owen") else R,
                    b * (b - 1) if mode in ("permute", "owen") else None,
                )
                kmax = 0
            k0 = 0
            if scalar and xp.name == "numpy" and mode in ("permute", "owen") and pixel.size == 1:
                K = _prefix_digits(b, kmax, index.size)
                if K:
                    # one pixel, many indices: the first K scrambled digits (and, for owen,
                    # the tree node reached) depend only on index mod b^K, so run those
                    # digit steps once per residue and gather them per lane
                    bK = b**K
                    R_tab, s_tab = self._halton_prefix(xp, b, w, s0, bb1, np.arange(bK, dtype=np.uint32), K)
                    v = xp.mod(index, bK).astype(np.intp)
                    q = xp.div(index, bK)
                    R = np.take(R_tab, v, mode="clip")
                    if mode == "owen":
                        s = np.take(s_tab, v, mode="clip")
                    w = w // bK
                    k0 = K
            for k in range(k0, kmax):
                q2 = div(q)
                e = q - q2 * b
                if mode == "permute":
                    s = mix32(s0 ^ ((k + 1) * _DIGIT_SALT & 0xFFFFFFFF))
                if mode == "permute" or mode == "owen":
                    r = xp.mulhi(s, bb1)  # uniform in [0, b(b-1))
                    if mode == "owen":
                        # next node of the digit tree: depends on the whole prefix
                        s_next = mix32(s + (e + 1) * _GOLD)
                    if scalar:
                        ra = div(r)  # constant divisor: cheap on numpy
                    else:
                        # floor(floor(s b(b-1) / 2^32) / b) == floor(s (b-1) / 2^32): one
                        # mulhi replaces a per-lane division (same integer)
                        ra = xp.mulhi(s, b1)
                    x = (ra + 1) * e + (r - ra * b)  # a*e + c, a in [1,b), c in [0,b)
                    e = x - div(x) * b
                if scalar:
                    R = R + e * w
                    q = q2
                    if mode == "owen":
                        s = s_next
                    w = w // b
                    if mode in ("none", "rotation") and xp.name == "numpy" and not q.any():
                        break  # remaining digits are 0 and add nothing: exact early exit
                else:
                    # Horner form: after the n active steps R = sum e_k b^(n-1-k), the same
                    # integer as R + e*w with w = b^(n-1-k), without a per-lane w // b
                    active = nmask[0] > k
                    R = xp.where(active, R * b + e, R)
                    q = xp.where(active, q2, q)
                    if mode == "owen":
                        s = xp.where(active, s_next, s)
            if scalar:
                u = xp.to_u32(xp.div(xp.to_u64(R) << 32, bpow))
            else:
                u = udiv_scaled(xp, xp.to_u64(R) << 32, bpow, inv)
            if mode == "permute" or mode == "owen":
                # digits below b^-n: one uniform value (see module docstring); q > 0 only
                # for index >= b^n
                if mode == "owen":
                    tail = mix32(s ^ (q * _GOLD + 0x7F4A7C15))
                else:
                    tail = mix32(s0 ^ (q * _GOLD + 0x7F4A7C15))
                if scalar:
                    # tail < 2^32: a uint32 division by the constant (0 when b^n = 2^32)
                    u = u + (xp.div(tail, bpow) if bpow < 2**32 else 0)
                else:
                    u = u + udiv_scaled(xp, xp.to_u64(tail), bpow, inv)
        if mode == "rotation":
            u = u + hash3(seed ^ _ROT_SALT, xp.asuint(dim) if scalar else dim, pixel)
        return u

    def _halton_prefix(self, xp, b, w, s0, bb1, v, K):
        """The first ``K`` digit steps of the numpy scalar loop of :meth:`_halton`, tabulated.

        Returns ``(R, s)`` for every residue ``v = index mod b^K`` (``v`` is unused beyond
        its size): the digit sum so far and (owen) the tree node reached.  Built level by
        level: the entry ``e b^k + u`` of level ``k + 1`` extends residue ``u`` by digit ``e``,
        so the table costs about ``b^K b/(b-1)`` digit steps rather than ``K b^K``.
        """
        owen = self.randomization == "owen"
        R = np.zeros(1, np.uint32)
        st = np.asarray(s0, dtype=np.uint32).reshape(1)
        digits = np.arange(b, dtype=np.uint32)[:, None]  # digit k of the new entries
        for k in range(K):
            sk = st if owen else mix32(s0 ^ ((k + 1) * _DIGIT_SALT & 0xFFFFFFFF))
            r = xp.mulhi(sk, bb1)
            ra = r // b
            x = (ra + 1) * digits + (r - ra * b)  # (b, b^k)
            e = x - (x // b) * b
            R = (R + e * np.uint32(w)).reshape(-1)
            if owen:
                st = mix32(st + (digits + 1) * _GOLD).reshape(-1)
            w = w // b
        if not owen:
            st = np.broadcast_to(st, R.shape)
        return R, st

    @staticmethod
    def _digits_drjit(xp, mode, b, n, div, q, R, s0, bb1):
        """The per-lane digit loop of :meth:`_halton` as a ``drjit.while_loop`` (same values).

        Returns ``(q, R, s)`` after ``n`` (per lane) digit steps.
        """
        dr = xp.dr
        b1 = b - 1

        def body(k, q, R, s):
            q2 = div(q)
            e = q - q2 * b
            if mode in ("permute", "owen"):
                sk = mix32(s0 ^ ((k + 1) * _DIGIT_SALT)) if mode == "permute" else s
                r = xp.mulhi(sk, bb1)
                ra = xp.mulhi(sk, b1)  # == r // b (see _halton)
                x = (ra + 1) * e + (r - ra * b)
                if mode == "owen":
                    s = mix32(s + (e + 1) * _GOLD)  # the unscrambled digit picks the node
                e = x - div(x) * b
            return k + 1, q2, R * b + e, s

        k0 = dr.zeros(xp.UInt32, dr.width(q))
        _, q, R, s = dr.while_loop(
            state=(k0, q, R, s0),
            cond=lambda k, q, R, s: k < n,
            body=body,
            labels=("k", "q", "R", "s"),
            label="halton_digits",
        )
        return q, R, s

    def _base2_scrambled(self, xp, seed, pixel, index, dim, n):
        """The general digit loop specialised to b = 2 (numpy speed path, same values).

        In base 2 the affine permutation is ``e -> e xor c`` with ``c = mulhi(s, 2) = s >> 31``
        (``a = 1``), ``R`` is assembled by shifts and the final scalings by 2^n are shifts.
        """
        owen = self.randomization == "owen"
        s0 = hash3(seed ^ _SCR_SALT, xp.asuint(dim), pixel)
        s = s0
        R = xp.full_like(index, 0)
        k0 = 0
        K = _prefix_digits(2, n, index.size) if pixel.size == 1 else 0
        if K:
            # one pixel: the first K bits' scrambling depends on index mod 2^K only
            # (see _halton); tabulate it and gather
            # level by level: entry d 2^k + u extends residue u by bit d
            R_tab = np.zeros(1, np.uint32)
            s_tab = np.asarray(s0, dtype=np.uint32).reshape(1)
            bits = np.arange(2, dtype=np.uint32)[:, None]
            for k in range(K):
                sk = s_tab if owen else mix32(s0 ^ ((k + 1) * _DIGIT_SALT & 0xFFFFFFFF))
                R_tab = (R_tab | ((bits ^ (sk >> 31)) << (n - 1 - k))).reshape(-1)
                if owen:
                    s_tab = mix32(s_tab + (bits + 1) * _GOLD).reshape(-1)
            vi = (index & ((1 << K) - 1)).astype(np.intp)
            R = np.take(R_tab, vi, mode="clip")
            if owen:
                s = np.take(s_tab, vi, mode="clip")
            k0 = K
        for k in range(k0, n):
            d = (index >> k) & 1
            if not owen:
                s = mix32(s0 ^ ((k + 1) * _DIGIT_SALT & 0xFFFFFFFF))
            R |= (d ^ (s >> 31)) << (n - 1 - k)
            if owen:
                s = mix32(s + (d + 1) * _GOLD)
        q = index >> n if n < 32 else xp.full_like(index, 0)
        tail = mix32((s if owen else s0) ^ (q * _GOLD + 0x7F4A7C15))
        if n == 32:
            return R
        return (R << (32 - n)) + (tail >> n)


@register("halton_fixed")
class HaltonFixedSampler(HaltonSampler):
    """The unrandomized Halton sequence, identical in every pixel.

    Same values as ``halton`` with ``randomization="none"``; it exists under its own
    name because it is the lecture's cautionary example: every pixel integrates with
    the same regular point set, so errors are correlated and patterns appear.

    References
    ----------
    .. [1] J. H. Halton, Numer. Math. 2 (1960) 84-90.
    """

    param_names = ()
    default_randomization = "none"
    nested = True
    randomized = False
    mse_rates = HaltonSampler.RANDOMIZATION_FACTS["none"][2]

    @classmethod
    def _randomization(cls, params):
        return "none"

    def __init__(self, seed=0, spp=None, **params):
        if "randomization" in params:
            raise SamplerError(
                "sampler 'halton_fixed' is unrandomized and takes no randomization",
                key="randomization",
                allowed="none here; 'halton' with randomization: none|rotation|permute|owen",
            )
        super().__init__(seed=seed, spp=spp, randomization="none", **params)
