"""``points``: precomputed point sets from a file, tiled over the image.

Parameters (``{name: points, params: {file: tiles.npz, ...}}``):

``file``
    ``.npy``; ``.npz`` (its only array, or the one named by ``key``, default ``points``
    when there are several); or UTK's plain-text point files (``.dat``/``.txt``: one point
    per line, coordinates separated by whitespace, point sets separated by lines starting
    with ``#``).  A relative path is relative to the working directory.
``shift``
    ``toroidal`` (default): a Cranley–Patterson rotation per (seed, pixel, dim), i.e.
    the point set shifted modulo 1 by a hashed uniform vector -- unbiased per pixel,
    keeps the set's toroidal structure, decorrelates pixels.  ``tile``: the tile grid is
    offset by a hashed (x, y) per seed, the values are the file's own.  ``none``: the
    file's values, the same for every seed (deterministic).
``tile_width``
    For UTK files holding several sets: sets per tile row (default: all sets in one row).

Array shapes: ``(spp, dims)`` -- one set shared by every pixel -- or ``(tile_h, tile_w,
spp, dims)``: pixel ``(x, y)`` (``pixel = y * width + x``; the renderers pass ``width``)
takes the set of tile cell ``((y + oy) mod tile_h, (x + ox) mod tile_w)`` (``ox = oy =
0`` unless ``shift: tile``).  ``dims`` is :attr:`max_dims`; dimensions past it and indices
``>= spp`` are independent uniform padding (a salted hash, as the built-ins pad), so a
renderer's later bounces stay defined.

Validated on load, each a one-line :class:`SamplerError`: file readable and of a known
format, rank 2 or 4, at least one point and one dimension, finite, in ``[0, 1)``, at most
2^26 values; at construction the requested ``spp`` must not exceed the file's.

Values are stored as ``floor(v * 2^32)`` uint32 and returned through ``xp.to_float``
(top 24 bits), so numpy and Dr.Jit agree bit for bit; in the Mitsuba bridge the table
is a Dr.Jit array read with ``gather``.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np

from ._hash import hash2, hash3, hash4
from .base import Sampler, SamplerError, SamplerFacts, check_int, register

SHIFTS = ("toroidal", "tile", "none")
MAX_VALUES = 1 << 26
_SHIFT_SALT = 0x2C1B3C6D
_TILE_SALT = 0x297A2D39
_PAD_SALT = 0x5BD1E995
_TABLES: dict = {}


def read_points(path, key: str | None = None, tile_width: int | None = None) -> np.ndarray:
    """The float64 point array of ``path`` (shape ``(spp, dims)`` or ``(th, tw, spp, dims)``), validated."""
    p = Path(path)
    where = f"sampler 'points': {p}"
    if not p.is_file():
        raise SamplerError(f"{where}: no such file", key="file")
    suffix = p.suffix.lower()
    try:
        if suffix == ".npy":
            a = np.load(p, allow_pickle=False)
        elif suffix == ".npz":
            with np.load(p, allow_pickle=False) as z:
                keys = list(z.keys())
                if key is None:
                    key = keys[0] if len(keys) == 1 else "points"
                if key not in keys:
                    raise SamplerError(
                        f"{where}: no array {key!r} in the archive",
                        key="key",
                        allowed=", ".join(keys) or "none (empty archive)",
                    )
                a = z[key]
        elif suffix in (".dat", ".txt", ".pts"):
            a = _read_utk(p, tile_width, where)
        else:
            raise SamplerError(
                f"{where}: unknown point-file format {suffix or '(none)'!r}",
                key="file",
                allowed=".npy, .npz, .dat/.txt/.pts (UTK text)",
            )
    except SamplerError:
        raise
    except (OSError, ValueError) as exc:
        raise SamplerError(f"{where}: cannot read it ({' '.join(str(exc).split())})", key="file") from None
    if a.dtype.kind not in "fiu":
        raise SamplerError(f"{where}: values must be numbers, got dtype {a.dtype}", key="file")
    if a.ndim not in (2, 4):
        raise SamplerError(
            f"{where}: array shape {a.shape} has rank {a.ndim}",
            key="file",
            allowed="(spp, dims) or (tile_h, tile_w, spp, dims)",
        )
    if 0 in a.shape:
        raise SamplerError(f"{where}: array shape {a.shape} holds no points", key="file")
    if a.size > MAX_VALUES:
        raise SamplerError(f"{where}: {a.size} values is too many", key="file", allowed=f"<= {MAX_VALUES}")
    a = a.astype(np.float64)
    if not np.isfinite(a).all():
        i = np.argwhere(~np.isfinite(a))[0]
        raise SamplerError(
            f"{where}: non-finite value {float(a[tuple(i)])} at index {tuple(int(v) for v in i)}",
            key="file",
            allowed="values in [0, 1)",
        )
    bad = (a < 0) | (a >= 1)
    if bad.any():
        i = np.argwhere(bad)[0]
        raise SamplerError(
            f"{where}: value {float(a[tuple(i)])!r} at index {tuple(int(v) for v in i)} is outside [0, 1)",
            key="file",
            allowed="values in [0, 1)",
        )
    return a


def _read_utk(p: Path, tile_width, where) -> np.ndarray:
    sets, cur = [], []
    with open(p, encoding="utf-8") as f:
        for lineno, line in enumerate(f, 1):
            text = line.strip()
            if text.startswith("#"):
                if cur:
                    sets.append(cur)
                cur = []
                continue
            if not text:
                continue
            try:
                cur.append([float(v) for v in text.replace(",", " ").split()])
            except ValueError:
                raise SamplerError(f"{where}:{lineno}: not a line of numbers: {text[:40]!r}", key="file") from None
    if cur:
        sets.append(cur)
    if not sets:
        raise SamplerError(f"{where}: no points in the file", key="file")
    shapes = {(len(s), len(s[0])) for s in sets}
    if any(len(row) != len(sets[0][0]) for s in sets for row in s) or len(shapes) != 1:
        raise SamplerError(
            f"{where}: point sets differ in size or dimension ({sorted(shapes)})",
            key="file",
            allowed="every set with the same number of points and coordinates",
        )
    a = np.array(sets, dtype=np.float64)  # (K, spp, dims)
    if a.shape[0] == 1:
        return a[0]
    tw = a.shape[0] if tile_width is None else tile_width
    if a.shape[0] % tw:
        raise SamplerError(
            f"{where}: {a.shape[0]} point sets do not fill rows of tile_width={tw}",
            key="tile_width",
            allowed=f"a divisor of {a.shape[0]}",
        )
    return a.reshape(a.shape[0] // tw, tw, a.shape[1], a.shape[2])


def _load(path, key, tile_width):
    """(uint32 table, shape, sha256) of a points file, cached by path, size and mtime."""
    p = os.path.abspath(path)
    try:
        st = os.stat(p)
        stamp = (p, st.st_size, st.st_mtime_ns, key, tile_width)
    except OSError:
        stamp = None
    hit = _TABLES.get(stamp) if stamp else None
    if hit is None:
        a = read_points(path, key, tile_width)
        if a.ndim == 2:
            a = a[None, None]
        table = np.floor(a * 2.0**32).astype(np.uint32).reshape(-1)  # exact: a < 1
        digest = hashlib.sha256(Path(p).read_bytes()).hexdigest()
        hit = (table, a.shape, digest)
        if stamp:
            _TABLES[stamp] = hit
    return hit


@register("points")
class PointsSampler(Sampler):
    """Precomputed point sets from a file, tiled over the image (module docstring).

    Parameters
    ----------
    seed : int
    spp : int, optional
        At most the file's points per set.
    file : str
        Point file (``.npy``, ``.npz``, UTK text).
    shift : {"toroidal", "tile", "none"}
    key : str, optional
        Array name inside an ``.npz``.
    tile_width : int, optional
        Sets per tile row for multi-set UTK files.
    width, height : int
        Image size (the renderers pass it); ``width`` maps flat pixel ids to tiles.

    References
    ----------
    .. [1] R. Cranley, T. N. L. Patterson, SIAM J. Numer. Anal. 13(6) (1976) 904-914.
    .. [2] H. Perrier et al., "Sequences with low-discrepancy blue-noise 2-D projections",
       CGF 37(2) (2018) (UTK, the UnicornTK point-set toolkit and its file format).
    """

    param_names = ("file", "shift", "key", "tile_width", "width", "height")
    needs_data = True  # no default: a file is required
    nested = True  # the value of sample i does not depend on spp
    randomized = True  # class default: shift "toroidal"; see facts_for
    mse_rates: dict = {}  # a file carries no theory

    @classmethod
    def facts_for(cls, params):
        shift = params.get("shift", "toroidal")
        return SamplerFacts(nested=True, randomized=shift != "none", mse_rates={})

    @classmethod
    def provenance_for(cls, params):
        if "file" not in params:
            return {}
        _, shape, digest = _load(params["file"], params.get("key"), params.get("tile_width"))
        return {"points_file": str(params["file"]), "points_sha256": digest, "points_shape": list(shape)}

    def __init__(
        self,
        seed=0,
        spp=None,
        file=None,
        shift="toroidal",
        key=None,
        tile_width=None,
        width=None,
        height=None,
        **params,
    ):
        super().__init__(seed=seed, spp=spp, **params)
        if file is None:
            raise SamplerError(
                "sampler 'points' needs a point file", key="file", allowed="file: <path>.npy | .npz | UTK .dat/.txt"
            )
        if shift not in SHIFTS:
            raise SamplerError(f"sampler 'points': unknown shift {shift!r}", key="shift", allowed=", ".join(SHIFTS))
        tile_width = check_int(tile_width, "sampler 'points': tile_width", 1, allow_none=True, key="tile_width")
        width = check_int(width, "sampler 'points': width", 1, allow_none=True, key="width")
        self.table, shape, self.sha256 = _load(file, key, tile_width)
        self.tile_h, self.tile_w, self.n, self.dims = (int(v) for v in shape)
        if self.spp is not None and self.spp > self.n:
            raise SamplerError(
                f"sampler 'points': spp {self.spp} exceeds the file's {self.n} points per set",
                key="spp",
                allowed=f"spp <= {self.n}",
            )
        if (self.tile_h, self.tile_w) != (1, 1) and width is None:
            raise SamplerError(
                "sampler 'points': a tiled file needs the image width",
                key="width",
                allowed="width=<pixels> (the renderers pass it)",
            )
        self.width = width or 1
        self.shift = shift
        self.max_dims = self.dims
        self.randomized = shift != "none"
        self.params = {"file": str(file), "shift": shift}
        for k, v in (("key", key), ("tile_width", tile_width), ("width", width), ("height", height)):
            if v is not None:
                self.params[k] = v

    def _cell(self, xp, pixel, seed):
        """Flat tile-cell id of each pixel (0 for a single shared set)."""
        if (self.tile_h, self.tile_w) == (1, 1):
            return xp.full_like(pixel, 0)
        y = xp.div(pixel, self.width)
        x = pixel - y * self.width
        if self.shift == "tile":
            x = x + xp.mulhi(hash2(seed ^ _TILE_SALT, xp.full_like(pixel, 0)), self.tile_w)
            y = y + xp.mulhi(hash2(seed ^ _TILE_SALT, xp.full_like(pixel, 1)), self.tile_h)
        return xp.mod(y, self.tile_h) * self.tile_w + xp.mod(x, self.tile_w)

    def _sample(self, xp, pixel, index, dim):
        seed = xp.opaque(self.seed)
        d = xp.asuint(dim)
        cell = self._cell(xp, pixel, seed)
        i = xp.minimum(index, self.n - 1)
        dc = xp.minimum(d, self.dims - 1)
        u = xp.gather(self.table, (cell * self.n + i) * self.dims + dc)
        if self.shift == "toroidal":
            u = u + hash3(seed ^ _SHIFT_SALT, pixel, d)  # + shift mod 1 (uint32 wrap)
        pad = hash4(seed ^ _PAD_SALT, d, pixel, index)
        inside = (index < self.n) & (d < self.dims)
        return xp.to_float(xp.where(inside, u, pad))
