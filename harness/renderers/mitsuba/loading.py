"""Importing Mitsuba 3 in a chosen variant, after locating the LLVM library.

Mitsuba is imported lazily (inside functions), so importing this package is cheap and
never touches the LLVM library.  :func:`load_mitsuba` checks the variant (RGB,
compiled in, its backend started) and raises :class:`~harness.RendererError` with
a one-line reason otherwise.
"""

from __future__ import annotations

from harness import RendererError

DEFAULT_VARIANT = "llvm_ad_rgb"


def load_mitsuba(variant: str = DEFAULT_VARIANT):
    """Import Mitsuba, set ``variant`` and return the ``mitsuba`` module.

    For LLVM variants the LLVM shared library is located first
    (:func:`harness.llvm.ensure_llvm`); for CUDA variants a GPU must be present.

    Raises
    ------
    RendererError
        Unknown/unavailable variant, no LLVM library, or no CUDA device.
    """
    if not isinstance(variant, str) or not variant.endswith("_rgb"):
        raise RendererError(
            f"Mitsuba variant {variant!r} is not an RGB variant; scenes are RGB",
            key="variant",
            allowed="llvm_ad_rgb, cuda_ad_rgb, scalar_rgb",
        )
    from harness.llvm import ensure_llvm

    if variant.startswith("llvm"):
        ensure_llvm()
    else:
        # ``import drjit`` loads LLVM whatever the variant; point it at a good one
        # when there is one, but CUDA/scalar variants do not need it.
        try:
            ensure_llvm()
        except RendererError:
            pass
    try:
        import drjit as dr
        import mitsuba as mi
    except ImportError as e:  # pragma: no cover - mitsuba is a dependency
        raise RendererError(f"Mitsuba 3 is not importable ({e})", allowed="pip install mitsuba") from None
    if variant not in mi.variants():
        raise RendererError(
            f"Mitsuba variant {variant!r} is not compiled into this Mitsuba",
            key="variant",
            allowed=", ".join(v for v in mi.variants() if v.endswith("_rgb")),
        )
    if variant.startswith("cuda") and not dr.has_backend(dr.JitBackend.CUDA):
        raise RendererError(
            f"Mitsuba variant {variant!r} needs an NVIDIA GPU with a CUDA driver; none was found",
            key="variant",
            allowed="llvm_ad_rgb",
        )
    if variant.startswith("llvm") and not dr.has_backend(dr.JitBackend.LLVM):
        import os

        from harness.llvm import ENV, INSTALL_HINT

        raise RendererError(
            f"Dr.Jit's LLVM backend did not start with {ENV}={os.environ.get(ENV)!r}",
            key="variant",
            allowed=INSTALL_HINT,
        )
    if mi.variant() != variant:
        mi.set_variant(variant)
    return mi


class _quiet_log:
    """Raise Mitsuba's log level to Error inside a ``with`` block."""

    def __init__(self, mi):
        self.logger = mi.logger() if hasattr(mi, "logger") else mi.Thread.thread().logger()
        self.mi = mi

    def __enter__(self):
        self.level = self.logger.log_level()
        self.logger.set_log_level(self.mi.LogLevel.Error)

    def __exit__(self, *exc):
        self.logger.set_log_level(self.level)
