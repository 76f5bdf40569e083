"""What a progressive job charges each of its levels: the seconds of a render of its own.

A progressive job renders every spp level of a nested sampler from one render at the
top level (``Renderer.render_levels``).  Its levels' ``render_seconds`` feed the
report's equal-time figures, so each must be what a separate render at that spp would
have taken, not a share of the job: a separate render costs a fixed part (its set-up,
its first launches) plus a part per sample, and a share ``n / N`` of the job charges the
fixed part in proportion to the samples, which makes the lower levels too cheap and,
through random's time line, every equal-time speed-up too large.

Both renderers time their job in passes that end at every level and fit the passes'
seconds with one model, here.
"""

from __future__ import annotations

import numpy as np


def level_seconds(passes, levels, lanes_spp: int, setup: float, seconds: float) -> list[float]:
    """Render seconds of each level of a progressive job, as a render of its own would take.

    ``passes`` are the job's ``(samples, seconds)`` per pass (each pass ends where a
    level or a chunk of ``lanes_spp`` samples per pixel does; a renderer whose render at
    any spp is one pass gives ``lanes_spp`` >= the top level).  A pass costs a fixed part F
    (launching its work, the sensor and sampler set-up) plus c per sample; ``t = F + c m``
    is fitted over the passes by Theil-Sen (a pass that compiled its kernels is one
    outlier, not a bias of the fit), and level ``n`` is charged
    ``setup + F ceil(n / lanes_spp) + c n``: the passes a render at ``n`` spp makes, plus
    the job's once-per-render ``setup``.  Where the passes do not have two sizes each
    level is charged its share ``n / N`` of ``seconds``, the job's wall time.  A negative
    fitted slope (noise where the fixed part dominates) counts as 0: each pass then costs
    the passes' median.

    Why not the share everywhere: at 1-64 spp a progressive Mitsuba job makes 7 passes
    where a render of 64 spp makes 1, so its fixed cost, pro-rated by samples, charged the
    top level 2-4x a standalone render's time at 32^2 (and the equal-time speed-ups
    against a nested sampler grew by that factor).
    """
    top = levels[-1]
    share = [seconds * n / top for n in levels]
    sizes = np.array([m for m, _ in passes], dtype=np.float64)
    times = np.array([t for _, t in passes], dtype=np.float64)
    if len(passes) < 2 or len(np.unique(sizes)) < 2:
        return share
    from scipy.stats import theilslopes

    c = float(theilslopes(times, sizes)[0])
    if not np.isfinite(c):
        return share
    # a negative slope is noise on passes whose fixed part dominates (small films): the
    # per-sample part is then taken as 0 and a pass costs its median
    c = max(c, 0.0)
    f = max(float(np.median(times - c * sizes)), 0.0)
    return [setup + f * -(-n // lanes_spp) + c * n for n in levels]
