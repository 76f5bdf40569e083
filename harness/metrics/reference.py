"""Reference images that know their own noise.

A reference is itself a Monte Carlo estimate.  It is rendered as ``batches``
independent renders of ``spp`` samples each; their mean is the reference and the
spread between batches estimates the per-pixel variance *of that mean*, which
:func:`harness.metrics.error.mse_corrected` subtracts from the measured MSE.

References
----------
.. [1] A. Celarek, W. Jakob, M. Wimmer, J. Lehtinen, "Quantifying the error of
   light transport algorithms", Computer Graphics Forum 38(4) (EGSR), 2019
   (many short independent renders to estimate expected error and per-pixel
   variance).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Reference:
    """A reference image with its per-pixel variance of the mean.

    Attributes
    ----------
    mean : float32 array (H, W, 3)
        Linear RGB reference (mean of the batches).
    var_of_mean : float32 array (H, W, 3)
        Unbiased estimate of ``Var[mean]`` per pixel and channel:
        ``s^2 / batches`` with ``s^2`` the between-batch sample variance (ddof=1).
        Zeros mean "noise-free" (e.g. an analytic reference).
    spp : int
        Samples per pixel of each batch.
    batches : int
        Number of independent batches (>= 2 for a variance estimate).
    lum_var_of_mean : float array (H, W), optional
        Variance of the mean of the luminance, which unlike the channel variances
        carries the channels' covariance; computed by :meth:`from_batches`.
    metadata : dict
        Free-form provenance (renderer, sampler, seed range, hash).
    half_mean : float32 array (H, W, 3), optional
        Mean of the odd-numbered batches (``half_batches`` of them), an estimate
        independent of the even-numbered ones: relMSE's denominator
        (:func:`harness.metrics.error.relmse_columns`).  ``None`` when unknown (an
        analytic reference, a cache entry written without it).
    half_batches : int
        Number of batches in ``half_mean`` (0 without one).
    """

    mean: np.ndarray
    var_of_mean: np.ndarray
    spp: int
    batches: int
    lum_var_of_mean: np.ndarray | None = None
    metadata: dict = field(default_factory=dict)
    half_mean: np.ndarray | None = None
    half_batches: int = 0

    def __post_init__(self):
        self.mean = np.asarray(self.mean, dtype=np.float32)
        if self.var_of_mean is None:
            self.var_of_mean = np.zeros_like(self.mean)
        self.var_of_mean = np.asarray(self.var_of_mean, dtype=np.float32)
        if self.mean.ndim != 3 or self.mean.shape[2] != 3:
            raise ValueError(f"reference mean must be (H, W, 3), got {self.mean.shape}")
        if self.var_of_mean.shape != self.mean.shape:
            raise ValueError(f"var_of_mean shape {self.var_of_mean.shape} != mean shape {self.mean.shape}")
        if not np.all(np.isfinite(self.var_of_mean)) or np.any(self.var_of_mean < 0):
            raise ValueError("var_of_mean must be finite and non-negative")
        self.spp = int(self.spp)
        self.batches = int(self.batches)
        if self.half_mean is not None:
            self.half_mean = np.asarray(self.half_mean, dtype=np.float32)
            if self.half_mean.shape != self.mean.shape:
                raise ValueError(f"half_mean shape {self.half_mean.shape} != mean shape {self.mean.shape}")
            if not 0 < self.half_batches < self.batches:
                raise ValueError(f"half_batches must be in 1..{self.batches - 1}, got {self.half_batches}")
        self.half_batches = int(self.half_batches) if self.half_mean is not None else 0

    @property
    def shape(self):
        return self.mean.shape

    @property
    def total_spp(self) -> int:
        return self.spp * self.batches

    @classmethod
    def from_batches(cls, images, spp: int = 0, metadata: dict | None = None) -> Reference:
        """Build a reference from independent batch renders.

        Parameters
        ----------
        images : sequence of (H, W, 3) arrays or :class:`harness.images.Image`
            Independent renders (different seeds) with equal sample counts.
        spp : int
            Samples per pixel of each batch (taken from Image metadata if 0).
        """
        arrs = []
        for im in images:
            px = getattr(im, "pixels", im)
            if spp == 0 and hasattr(im, "metadata"):
                spp = int(im.metadata.get("spp", 0))
            arrs.append(np.asarray(px, dtype=np.float64))
        if len(arrs) < 2:
            raise ValueError("a reference needs at least 2 independent batches to estimate its variance")
        stack = np.stack(arrs)
        B = stack.shape[0]
        mean = stack.mean(axis=0)
        var_of_mean = stack.var(axis=0, ddof=1) / B
        from ._color import luminance  # = harness.images.luminance, without importing colour

        lum = luminance(stack)
        lum_var = lum.var(axis=0, ddof=1) / B
        # odd-numbered batches: independent of the even ones (relMSE's denominator)
        half = stack[1::2].mean(axis=0)
        return cls(
            mean=mean,
            var_of_mean=var_of_mean,
            spp=spp,
            batches=B,
            lum_var_of_mean=lum_var,
            metadata=dict(metadata or {}),
            half_mean=half,
            half_batches=B // 2,
        )
