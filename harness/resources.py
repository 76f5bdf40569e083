"""Memory and disk estimates of a planned run, checked before anything is written.

``samplerbench run`` plans the jobs (which loads the scenes and renderers but allocates
no image), then calls :func:`check` before it creates the run folder.  A run whose
peak memory exceeds the machine's available memory is refused (one line with the
estimate, exit 2); a run whose outputs exceed the free disk space is refused unless
``--force`` is given.

The model is per pixel, from measurements of one job in a fresh process (the job's
peak RSS, read from ``VmHWM`` after resetting it through ``/proc/self/clear_refs``,
over the RSS after a warm-up render; Cornell box, spp 4, 256^2 to 1024^2 pixels, on
the development machine):

==========================  ==================  =========================================
what                        measured            model constant
==========================  ==================  =========================================
embree render               82 B/pixel          :data:`EMBREE_RENDER_BYTES` 96 B/pixel
mitsuba render (llvm)       115 MB for 1M px    48 B/pixel + 24 B/lane
                            x 4 spp (4M lanes)  (:data:`MITSUBA_PIXEL_BYTES`, ``_LANE``)
metrics of one row          1.2-1.3 kB/pixel    :data:`METRICS_BYTES` 1536 B/pixel
process after imports       185-344 MB peak     :data:`PROCESS_BYTES` 400 MB
==========================  ==================  =========================================

Mitsuba lanes are ``min(pixels x spp, max(pixels, max_lanes))`` (the renderer's
passes).  A worker's peak is the largest job it may run (render plus metrics); the
main process combines references (``batches`` float32 images plus float64 mean and
variance) and builds the report.  Disk: every output EXR is counted at 12 bytes a
pixel (float32 RGB; ZIP compression does not shrink render noise much) plus
:data:`FILE_OVERHEAD_BYTES` for its header, sidecar and row JSON; reference batches,
mean and variance likewise; the report at 3 bytes a pixel per image it shows.
Estimates are upper bounds for typical scenes, not exact figures.
"""

from __future__ import annotations

import errno
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from harness import UserError

MiB = 1 << 20
GiB = 1 << 30
EMBREE_RENDER_BYTES = 96
MITSUBA_PIXEL_BYTES = 48
MITSUBA_LANE_BYTES = 24
MITSUBA_MAX_LANES = 1 << 24  # harness.renderers.mitsuba.renderer.DEFAULT_MAX_LANES
METRICS_BYTES = 1536
PROCESS_BYTES = 400 * MiB
CHUNK_BYTES = 16 * MiB  # embree path state per thread (2**15 paths)
EXR_BYTES = 12
FILE_OVERHEAD_BYTES = 16 * 1024
REPORT_PIXEL_BYTES = 3
REPORT_FIXED_BYTES = 4 * MiB


class ResourceError(UserError):
    """A run that would not fit in memory or on disk (refused before anything is written)."""


class DiskFullError(ResourceError):
    """A write failed for lack of space mid-run; what finished before is kept."""


#: errno values of "the disk is full" (no space, over quota, over RLIMIT_FSIZE)
_FULL_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG}


def disk_full(exc: BaseException) -> DiskFullError | None:
    """A :class:`DiskFullError` if ``exc`` is a write failure for lack of space, else None.

    Python's own writes raise ``OSError`` with the errno; OpenEXR raises a
    ``RuntimeError`` whose message carries the C library's ``strerror`` text (no errno),
    so that text is matched too.
    """
    if isinstance(exc, OSError) and exc.errno in _FULL_ERRNOS:
        what = f"{exc.filename}: {exc.strerror}" if exc.filename else (exc.strerror or str(exc))
    elif isinstance(exc, RuntimeError) and any(os.strerror(e) in str(exc) for e in _FULL_ERRNOS):
        what = str(exc)
    else:
        return None
    return DiskFullError(
        f"disk full while writing ({what}); every job that finished before is kept "
        f"(each is written atomically, and a partial file is removed): free space and "
        f"rerun to resume"
    )


def _size(n: float) -> str:
    for unit, k in (("PiB", 1 << 50), ("TiB", 1 << 40), ("GiB", GiB), ("MiB", MiB)):
        if n >= k:
            return f"{n / k:.3g} {unit}"
    return f"{int(n)} bytes"


@dataclass
class Estimate:
    """Peak memory and disk bytes of a run, with the parts they were added from."""

    memory: int = 0
    disk: int = 0
    memory_parts: dict = field(default_factory=dict)
    disk_parts: dict = field(default_factory=dict)
    largest_job: str = ""

    def summary(self) -> str:
        return f"estimated peak memory {_size(self.memory)}, disk {_size(self.disk)} (largest job: {self.largest_job})"


def _pixels(job) -> int:
    w, h = job.scene.resolution
    return int(w) * int(h)


def render_bytes(renderer: str, pixels: int, spp: int, options: dict | None = None) -> int:
    """Memory of one render beyond the process's own (see the module's table)."""
    if renderer == "mitsuba":
        max_lanes = int((options or {}).get("max_lanes", MITSUBA_MAX_LANES))
        lanes = min(pixels * spp, max(pixels, max_lanes))
        return MITSUBA_PIXEL_BYTES * pixels + MITSUBA_LANE_BYTES * lanes
    # embree and the analytic renderer accumulate float64 sums per pixel
    return EMBREE_RENDER_BYTES * pixels + CHUNK_BYTES


def estimate(p, workers: int, local: bool = True) -> Estimate:
    """Peak memory and disk of plan ``p`` run by ``workers`` local processes.

    ``local=False`` (Dask): the jobs run on other machines, so only this process's
    memory counts; their outputs still land in this run folder and cache.
    """
    est = Estimate()
    worst, worst_name = 0, ""
    for j in p.renders:
        px = _pixels(j)
        b = render_bytes(j.renderer.name, px, int(j.spp), j.renderer.options) + METRICS_BYTES * px
        if b > worst:
            worst, worst_name = b, f"{j.id} at {j.scene.resolution[0]}x{j.scene.resolution[1]}"
    combine = 0
    for rp in p.refs.values():
        for j in rp.jobs:
            b = render_bytes(j.renderer.name, _pixels(j), int(j.spp), j.renderer.options)
            if b > worst:
                worst, worst_name = b, j.id
        if not rp.cached:
            combine = max(combine, rp.pixels * (rp.batches * EXR_BYTES + 48))
    report_px = max((_pixels(j) for j in p.renders), default=0)
    main = PROCESS_BYTES + max(combine, METRICS_BYTES * report_px)
    ntodo = len(p.renders) + sum(len(rp.todo) for rp in p.refs.values())
    nproc = max(1, min(workers, ntodo)) if local else 0
    if local and workers == 1:
        # inline: the jobs run in this process
        est.memory_parts = {"this process": PROCESS_BYTES + max(worst, combine, METRICS_BYTES * report_px)}
    else:
        est.memory_parts = {"this process": main, f"{nproc} workers": nproc * (PROCESS_BYTES + worst)}
    est.memory = sum(est.memory_parts.values())
    est.largest_job = worst_name

    renders = sum(
        _pixels(j) * EXR_BYTES + FILE_OVERHEAD_BYTES for j in p.renders if not Path(j.row_out).exists()
    )  # a row on disk: written before
    refs = 0
    for rp in p.refs.values():
        if not rp.cached:
            refs += (len(rp.todo) + 2) * (rp.pixels * EXR_BYTES + FILE_OVERHEAD_BYTES)
    groups = {(j.scene.label, j.renderer.label, j.sampler.label): _pixels(j) for j in p.renders}
    report = REPORT_FIXED_BYTES + sum(4 * px * REPORT_PIXEL_BYTES for px in groups.values())
    # references are installed into the run folder as hard links where possible; a
    # copy (another filesystem) doubles them: counted, to be safe
    est.disk_parts = {"renders": renders, "references": 2 * refs, "report": report}
    est.disk = sum(est.disk_parts.values())
    return est


def available_memory() -> int:
    """Memory this process may still use: the system's available memory, or the
    cgroup (v2 or v1) limit minus its usage where that is smaller (containers)."""
    import psutil

    avail = int(psutil.virtual_memory().available)
    for limit_f, usage_f in (
        ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
        ("/sys/fs/cgroup/memory/memory.limit_in_bytes", "/sys/fs/cgroup/memory/memory.usage_in_bytes"),
    ):
        try:
            limit = Path(limit_f).read_text().strip()
            usage = int(Path(usage_f).read_text().strip())
        except (OSError, ValueError):
            continue
        if limit.isdigit() and int(limit) < (1 << 60):
            avail = min(avail, int(limit) - usage)
    return avail


def free_disk(path) -> int:
    """Free bytes on the filesystem that holds ``path`` (or its nearest existing parent)."""
    p = Path(path).resolve()
    while not p.exists() and p != p.parent:
        p = p.parent
    return int(shutil.disk_usage(p).free)


def check(
    est: Estimate,
    run_dir,
    cache_dir,
    *,
    force: bool = False,
    memory: int | None = None,
    free: dict | None = None,
    where: str | None = None,
    where_disk: str | None = None,
) -> None:
    """Refuse a run whose estimate exceeds available memory, or free disk unless ``force``.

    ``memory`` and ``free`` (path -> bytes) override the measured values (tests);
    ``where`` / ``where_disk`` name the config line each error points at.

    Raises
    ------
    ResourceError
        One line with the estimate and what is available.
    """
    avail = available_memory() if memory is None else memory
    if est.memory > avail:
        parts = ", ".join(f"{k} {_size(v)}" for k, v in est.memory_parts.items())
        raise ResourceError(
            f"the run needs about {_size(est.memory)} of memory ({parts}; largest job "
            f"{est.largest_job}), but {_size(avail)} is available; lower the "
            f"resolution or the number of workers",
            file=where,
        )
    run_dir, cache_dir = Path(run_dir), Path(cache_dir)
    need = {
        run_dir: est.disk_parts["renders"] + est.disk_parts["report"] + est.disk_parts["references"] // 2,
        cache_dir: est.disk_parts["references"] // 2,
    }
    if force:
        return
    # run folder and cache may share a filesystem: add up what lands on each device
    by_dev: dict = {}
    for path, n in need.items():
        q = path.resolve()
        while not q.exists() and q != q.parent:
            q = q.parent
        dev = os.stat(q).st_dev
        have = (free or {}).get(str(path))
        have = free_disk(q) if have is None else have
        d = by_dev.setdefault(dev, [0, have, str(path)])
        d[0] += n
    for n, have, path in by_dev.values():
        if n > have:
            raise ResourceError(
                f"the run's outputs need about {_size(n)} of disk, but {_size(have)} is "
                f"free at {path}; free space or pass --force",
                file=where_disk or where,
            )
