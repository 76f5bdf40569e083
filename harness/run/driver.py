"""Running a plan: reference batches first, each reference's renders as soon as it is ready.

Jobs are submitted longest first (LPT order), which keeps all workers busy until the
end; a render whose row verifies against a rebuilt but identical reference is not
redone.  The executor is any :class:`harness.run.executors.Executor`.
"""
from __future__ import annotations

import sys
import time
import warnings
from dataclasses import dataclass, field, replace

from harness import UserError, resources
from harness import store
from harness.run import cache
from harness.run.jobs import NestedRenderJob, ReferenceBatchJob, ReferenceFiles
from harness.run.plan import Plan, job_done, mark_done
from harness.run.references import combine_reference


@dataclass
class Stats:
    rendered: int = 0
    cached: int = 0
    failed: list = field(default_factory=list)
    render_seconds: float = 0.0
    metrics_seconds: float = 0.0
    job_seconds: float = 0.0
    phase_seconds: dict = field(default_factory=dict)
    ref_rendered: int = 0
    ref_cached: int = 0
    ref_damaged: list = field(default_factory=list)  # (cache_hash, why) of rebuilt entries


def _bar(total, desc):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="job", file=sys.stderr, disable=None, dynamic_ncols=True,
                leave=True)


def execute_plan(p: Plan, executor, progress: bool = True) -> Stats:
    """Run the plan: reference batches, then renders as their references become ready.

    Raises KeyboardInterrupt after stopping the executor and deleting temp files.

    A reference another run is building (its cache entry's lock is taken,
    :mod:`harness.run.cache`) is not rendered here: this run waits for the lock, then
    uses the entry if it verifies or builds it.  A damaged entry is reported with a
    warning and rebuilt.
    """
    st = Stats()
    mark_done(p)
    todo_refs = {rid: rp for rid, rp in p.refs.items() if not rp.cached}
    st.ref_cached = len(p.refs) - len(todo_refs)
    pending_renders: dict = {}
    for j in p.renders:
        if j.id in p.done and p.refs[j.reference_id].cached:
            st.cached += 1
        else:
            pending_renders.setdefault(j.reference_id, []).append(j)

    n_batches = sum(len(rp.todo) for rp in todo_refs.values())
    n_render = sum(len(v) for v in pending_renders.values())
    bar_ref = _bar(n_batches, "references") if progress and n_batches else None
    bar_rend = _bar(n_render, "renders") if progress and n_render else None
    futures = {}

    def submit_renders(reference_id):
        rp = p.refs[reference_id]
        run_paths = store.run_reference_paths(p.run_dir, *reference_id)
        half = bool(rp.meta.get("half_sha256"))
        ref_files = ReferenceFiles(mean=str(run_paths["mean"]), var=str(run_paths["var"]),
                                   spp=rp.spp // rp.batches, batches=rp.batches,
                                   mean_sha256=rp.meta["mean_sha256"],
                                   half=str(run_paths["half"]) if half else None,
                                   half_batches=int(rp.meta.get("half_batches", 0)) if half else 0)
        todo = []
        for j in pending_renders.pop(reference_id, []):
            if job_done(j, rp.meta["mean_sha256"]):  # a rebuilt reference came out identical
                p.done.add(j.id)
                st.cached += 1
                if bar_rend:
                    bar_rend.update(1)
                continue
            todo.append(j)
        pending_ids = {j.id for j in todo}
        for unit in sorted(p.units(todo), key=lambda j: -j.cost):
            if isinstance(unit, NestedRenderJob):
                # a progressive group runs whole: its levels that were cached render again
                again = [lv for lv in unit.levels if lv.id not in pending_ids]
                st.cached -= len(again)
                if bar_rend:
                    bar_rend.total += len(again)
                    bar_rend.refresh()
                job = replace(unit, threads=p.threads,
                              levels=tuple(replace(lv, reference=ref_files, threads=p.threads)
                                           for lv in unit.levels))
            else:
                job = replace(unit, reference=ref_files, threads=p.threads)
            futures[executor.submit(job)] = job

    def ref_ready(reference_id):
        rp = p.refs[reference_id]
        store.install_reference(p.run_dir, rp.scene, rp.renderer, p.cache_dir, rp.cache_hash)
        submit_renders(reference_id)
        # start them now: combining the next finished reference takes ~0.1 s in this
        # process, during which idle workers would otherwise wait for wait_any
        executor.dispatch()

    locks: dict = {}     # reference_id -> EntryLock this process holds (it builds the entry)
    waiting: set = set()  # reference_ids whose entry another run is building
    remaining: dict = {}

    def claim(rid) -> list | None:
        """Take the entry's lock: the batch jobs to run, or None (in use elsewhere, or
        another run has just finished it: then it is ready)."""
        rp = p.refs[rid]
        lock = cache.EntryLock(p.cache_dir, rp.cache_hash)
        if not lock.try_acquire():
            waiting.add(rid)
            return None
        meta = store.verify_cached_reference(p.cache_dir, rp.cache_hash)
        if meta is not None:  # built by another run since this one planned
            lock.release()
            rp.meta = meta
            st.ref_cached += 1
            ref_ready(rid)
            return None
        locks[rid] = lock
        # another run may have rendered some batches before it stopped
        rp.todo = [j for j in rp.jobs if store.verify(j.out) is None]
        remaining[rid] = len(rp.todo)
        return list(rp.todo)

    def built(rid):
        p.refs[rid].meta = combine_reference(p.refs[rid], p.cache_dir)
        st.ref_rendered += 1
        locks.pop(rid).release()  # the entry verifies: other runs may use it now
        ref_ready(rid)

    def start(rids):
        jobs = {}
        for rid in rids:
            todo = claim(rid)
            if todo is not None:
                jobs[rid] = todo
        for job in sorted((j for todo in jobs.values() for j in todo), key=lambda j: -j.cost):
            job = replace(job, threads=p.threads)
            futures[executor.submit(job)] = job
        for rid, todo in jobs.items():
            if not todo:  # all batches verified from an interrupted earlier run
                built(rid)

    try:
        for rid, rp in todo_refs.items():
            why = cache.damage(p.cache_dir, rp.cache_hash)
            if why:
                st.ref_damaged.append((rp.cache_hash, why))
                warnings.warn(f"reference cache entry {rp.cache_hash[:12]} ({rp.scene}/{rp.renderer}) is "
                              f"damaged: {why}; rebuilding it", stacklevel=2)
        # cached references: install now and start their renders first
        for rid, rp in p.refs.items():
            if rp.cached:
                ref_ready(rid)
        start(list(todo_refs))
        while futures or waiting:
            if waiting:
                retry = sorted(waiting)
                waiting.clear()
                start(retry)
                if not futures:
                    time.sleep(0.2)  # only other runs' references left to wait for
                    continue
            done = executor.wait_any(list(futures))
            for fut in done:
                job = futures.pop(fut)
                is_batch = isinstance(job, ReferenceBatchJob)
                res, exc = executor.outcome(fut)
                if exc is not None:
                    if isinstance(exc, UserError):
                        raise exc  # e.g. RendererError: the same for every job, stop now
                    full = resources.disk_full(exc)
                    if full is not None:  # every later job would fail the same way
                        raise full from None
                    level_ids = [lv.id for lv in job.levels] if isinstance(job, NestedRenderJob) else [job.id]
                    st.failed.extend((jid, f"{type(exc).__name__}: {exc}") for jid in level_ids)
                    bar = bar_ref if is_batch else bar_rend
                    if bar:
                        bar.update(len(level_ids))
                    if is_batch and job.reference_id in remaining:
                        # the renders of this reference cannot be measured
                        remaining.pop(job.reference_id)
                        for j in pending_renders.pop(job.reference_id, []):
                            st.failed.append((j.id, "its reference failed"))
                    continue
                st.render_seconds += res.get("render_seconds", 0.0)
                st.metrics_seconds += res.get("metrics_seconds", 0.0)
                st.job_seconds += res.get("seconds", 0.0)
                if is_batch:
                    if bar_ref:
                        bar_ref.update(1)
                    rid = job.reference_id
                    if rid in remaining:
                        remaining[rid] -= 1
                        if remaining[rid] == 0:
                            built(rid)
                else:
                    n = len(job.levels) if isinstance(job, NestedRenderJob) else 1
                    if bar_rend:
                        bar_rend.update(n)
                    st.rendered += n
    except BaseException:
        executor.close(kill=True)
        store.remove_tmp_files(p.run_dir)
        cleanup_cache_tmp(p, held={p.refs[rid].cache_hash for rid in locks})
        store.remove_unverified(p.run_dir / "renders")
        raise
    finally:
        for lock in locks.values():
            lock.release()
        for b in (bar_ref, bar_rend):
            if b:
                b.close()
    return st


def cleanup_cache_tmp(p: Plan, held: set = frozenset()) -> int:
    """Remove temp files of this plan's references from the (possibly shared) cache.

    Only entries no live process is building are touched: those whose lock this
    process holds (``held``: cache hashes) or can take now.
    """
    n = 0
    base = p.cache_dir / "references"
    for rp in p.refs.values():
        lock = None
        if rp.cache_hash not in held:
            lock = cache.EntryLock(p.cache_dir, rp.cache_hash)
            if not base.is_dir() or not lock.try_acquire():
                continue  # no cache yet, or another run is writing this entry
        try:
            n += store.remove_tmp_files(base / rp.cache_hash)
            if base.is_dir():
                for f in base.glob(f".{rp.cache_hash}.*{store.TMP_SUFFIX}"):
                    f.unlink(missing_ok=True)
                    n += 1
        finally:
            if lock is not None:
                lock.release()
    return n


def update_timings(p: Plan) -> None:
    """Record measured seconds per path sample per (renderer, scene) for --dry-run estimates."""
    path = p.cache_dir / "timings.json"
    t = store.read_json(path) or {}
    t.setdefault("version", store.VERSION)
    acc: dict = {}
    for j in p.renders:
        side = store.read_json(store.sidecar_path(j.out))
        if side and "render_seconds" in side:
            rate_id = f"{j.renderer.name}/{p.scene_hash[j.scene.label]}"
            a = acc.setdefault(rate_id, [0.0, 0])
            a[0] += side["render_seconds"]
            a[1] += j.cost
    for rate_id, (sec, samples) in acc.items():
        if samples:
            t[rate_id] = {"seconds_per_sample": sec / samples, "samples": samples}
    p.cache_dir.mkdir(parents=True, exist_ok=True)
    store.write_json_atomic(path, t)
