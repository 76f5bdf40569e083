"""Running a plan: reference batches first, each reference's renders as soon as it is ready.

Jobs are submitted longest first (LPT order), which keeps all workers busy until the
end; a render whose row verifies against a rebuilt but identical reference is not
redone.  The executor is any :class:`harness.run.executors.Executor`.
"""

from __future__ import annotations

import enum
import sys
import time
import warnings
from dataclasses import dataclass, field, replace

from harness import UserError, resources, store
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

    return tqdm(total=total, desc=desc, unit="job", file=sys.stderr, disable=None, dynamic_ncols=True, leave=True)


class Ref(enum.Enum):
    """Where one reference of the plan stands (the states of :class:`_Execution`).

    ``CACHED`` or ``TO_CLAIM`` when planned; ``TO_CLAIM``/``WAITING`` -> :meth:`_Execution.claim`
    -> ``WAITING`` (another run holds the entry's lock), ``READY`` (that run has just
    finished it) or ``BUILDING`` (this run holds the lock and runs the missing batches);
    ``BUILDING`` -> ``READY`` once its last batch is in, or ``FAILED`` when a batch fails.
    ``CACHED`` -> ``READY`` at the start.  Entering ``READY`` installs the reference in
    the run folder and submits its renders.
    """

    CACHED = "cached"
    TO_CLAIM = "to claim"
    WAITING = "waiting"
    BUILDING = "building"
    READY = "ready"
    FAILED = "failed"


class _Execution:
    """One :func:`execute_plan` call: the references' states, the jobs in flight, the stats."""

    def __init__(self, p: Plan, executor, progress: bool):
        self.p, self.executor = p, executor
        self.st = Stats()
        mark_done(p)
        self.state = {rid: Ref.CACHED if rp.cached else Ref.TO_CLAIM for rid, rp in p.refs.items()}
        self.st.ref_cached = sum(s is Ref.CACHED for s in self.state.values())
        self.pending_renders: dict = {}  # reference_id -> its renders not yet submitted
        for j in p.renders:
            if j.id in p.done and p.refs[j.reference_id].cached:
                self.st.cached += 1
            else:
                self.pending_renders.setdefault(j.reference_id, []).append(j)
        self.locks: dict = {}  # reference_id -> EntryLock this process holds (it builds the entry)
        self.remaining: dict = {}  # reference_id -> batches of a BUILDING reference still out
        self.futures: dict = {}  # future -> job
        n_batches = sum(len(p.refs[rid].todo) for rid, s in self.state.items() if s is Ref.TO_CLAIM)
        n_render = sum(len(v) for v in self.pending_renders.values())
        self.bar_ref = _bar(n_batches, "references") if progress and n_batches else None
        self.bar_rend = _bar(n_render, "renders") if progress and n_render else None

    def _in(self, state: Ref) -> list:
        return sorted(rid for rid, s in self.state.items() if s is state)

    # -- transitions --------------------------------------------------------------
    def ready(self, rid) -> None:
        """-> READY: install the reference, submit its renders and start them."""
        rp = self.p.refs[rid]
        self.state[rid] = Ref.READY
        store.install_reference(self.p.run_dir, rp.scene, rp.renderer, self.p.cache_dir, rp.cache_hash)
        self.submit_renders(rid)
        # start them now: combining the next finished reference takes ~0.1 s in this
        # process, during which idle workers would otherwise wait for wait_any
        self.executor.dispatch()

    def claim(self, rid) -> list | None:
        """TO_CLAIM/WAITING -> WAITING, READY or BUILDING: take the entry's lock; the
        batch jobs to run, or None (in use elsewhere, or another run has just finished
        it: then it is ready)."""
        p, rp = self.p, self.p.refs[rid]
        lock = cache.EntryLock(p.cache_dir, rp.cache_hash)
        if not lock.try_acquire():
            self.state[rid] = Ref.WAITING
            return None
        meta = store.verify_cached_reference(p.cache_dir, rp.cache_hash)
        if meta is not None:  # built by another run since this one planned
            lock.release()
            rp.meta = meta
            self.st.ref_cached += 1
            self.ready(rid)
            return None
        self.state[rid] = Ref.BUILDING
        self.locks[rid] = lock
        # another run may have rendered some batches before it stopped
        rp.todo = [j for j in rp.jobs if store.verify(j.out) is None]
        self.remaining[rid] = len(rp.todo)
        return list(rp.todo)

    def built(self, rid) -> None:
        """BUILDING -> READY: combine the batches into the cache entry, release its lock."""
        self.p.refs[rid].meta = combine_reference(self.p.refs[rid], self.p.cache_dir)
        self.st.ref_rendered += 1
        self.remaining.pop(rid, None)
        self.locks.pop(rid).release()  # the entry verifies: other runs may use it now
        self.ready(rid)

    def failed(self, rid) -> None:
        """BUILDING -> FAILED: the renders of this reference cannot be measured."""
        self.state[rid] = Ref.FAILED
        self.remaining.pop(rid)
        for j in self.pending_renders.pop(rid, []):
            self.st.failed.append((j.id, "its reference failed"))

    # -- submitting -----------------------------------------------------------------
    def start(self, rids) -> None:
        """Claim ``rids`` and submit their batch jobs, longest first."""
        jobs = {}
        for rid in rids:
            todo = self.claim(rid)
            if todo is not None:
                jobs[rid] = todo
        for job in sorted((j for todo in jobs.values() for j in todo), key=lambda j: -j.cost):
            job = replace(job, threads=self.p.threads)
            self.futures[self.executor.submit(job)] = job
        for rid, todo in jobs.items():
            if not todo:  # all batches verified from an interrupted earlier run
                self.built(rid)

    def submit_renders(self, rid) -> None:
        p, st, bar_rend = self.p, self.st, self.bar_rend
        rp = p.refs[rid]
        run_paths = store.run_reference_paths(p.run_dir, *rid)
        half = bool(rp.meta.get("half_sha256"))
        ref_files = ReferenceFiles(
            mean=str(run_paths["mean"]),
            var=str(run_paths["var"]),
            spp=rp.spp // rp.batches,
            batches=rp.batches,
            mean_sha256=rp.meta["mean_sha256"],
            half=str(run_paths["half"]) if half else None,
            half_batches=int(rp.meta.get("half_batches", 0)) if half else 0,
        )
        todo = []
        for j in self.pending_renders.pop(rid, []):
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
                job = replace(
                    unit,
                    threads=p.threads,
                    levels=tuple(replace(lv, reference=ref_files, threads=p.threads) for lv in unit.levels),
                )
            else:
                job = replace(unit, reference=ref_files, threads=p.threads)
            self.futures[self.executor.submit(job)] = job

    # -- finished jobs ------------------------------------------------------------------
    def finished(self, fut) -> None:
        job = self.futures.pop(fut)
        st = self.st
        is_batch = isinstance(job, ReferenceBatchJob)
        res, exc = self.executor.outcome(fut)
        if exc is not None:
            if isinstance(exc, UserError):
                raise exc  # e.g. RendererError: the same for every job, stop now
            full = resources.disk_full(exc)
            if full is not None:  # every later job would fail the same way
                raise full from None
            level_ids = [lv.id for lv in job.levels] if isinstance(job, NestedRenderJob) else [job.id]
            st.failed.extend((jid, f"{type(exc).__name__}: {exc}") for jid in level_ids)
            bar = self.bar_ref if is_batch else self.bar_rend
            if bar:
                bar.update(len(level_ids))
            if is_batch and self.state[job.reference_id] is Ref.BUILDING:
                self.failed(job.reference_id)
            return
        st.render_seconds += res.get("render_seconds", 0.0)
        st.metrics_seconds += res.get("metrics_seconds", 0.0)
        st.job_seconds += res.get("seconds", 0.0)
        if is_batch:
            if self.bar_ref:
                self.bar_ref.update(1)
            rid = job.reference_id
            if self.state[rid] is Ref.BUILDING:
                self.remaining[rid] -= 1
                if self.remaining[rid] == 0:
                    self.built(rid)
        else:
            n = len(job.levels) if isinstance(job, NestedRenderJob) else 1
            if self.bar_rend:
                self.bar_rend.update(n)
            st.rendered += n

    # -- the loop ---------------------------------------------------------------------------
    def run(self) -> Stats:
        p = self.p
        try:
            to_claim = [rid for rid, s in self.state.items() if s is Ref.TO_CLAIM]
            for rid in to_claim:
                rp = p.refs[rid]
                why = cache.damage(p.cache_dir, rp.cache_hash)
                if why:
                    self.st.ref_damaged.append((rp.cache_hash, why))
                    warnings.warn(
                        f"reference cache entry {rp.cache_hash[:12]} ({rp.scene}/{rp.renderer}) is "
                        f"damaged: {why}; rebuilding it",
                        stacklevel=3,
                    )
            # cached references: install now and start their renders first
            for rid in [rid for rid, s in self.state.items() if s is Ref.CACHED]:
                self.ready(rid)
            self.start(to_claim)
            while self.futures or self._in(Ref.WAITING):
                waiting = self._in(Ref.WAITING)
                if waiting:
                    self.start(waiting)
                    if not self.futures:
                        time.sleep(0.2)  # only other runs' references left to wait for
                        continue
                for fut in self.executor.wait_any(list(self.futures)):
                    self.finished(fut)
        except BaseException:
            self.executor.close(kill=True)
            store.remove_tmp_files(p.run_dir)
            cleanup_cache_tmp(p, held={p.refs[rid].cache_hash for rid in self.locks})
            store.remove_unverified(p.run_dir / "renders")
            raise
        finally:
            for lock in self.locks.values():
                lock.release()
            for b in (self.bar_ref, self.bar_rend):
                if b:
                    b.close()
        return self.st


def execute_plan(p: Plan, executor, progress: bool = True) -> Stats:
    """Run the plan: reference batches, then renders as their references become ready.

    Raises KeyboardInterrupt after stopping the executor and deleting temp files.

    A reference another run is building (its cache entry's lock is taken,
    :mod:`harness.run.cache`) is not rendered here: this run waits for the lock, then
    uses the entry if it verifies or builds it.  A damaged entry is reported with a
    warning and rebuilt.  The references' states and transitions are :class:`Ref`'s.
    """
    return _Execution(p, executor, progress).run()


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


# ---------------------------------------------------------------------------
# A whole run: the run folder's steps around execute_plan
# ---------------------------------------------------------------------------


@dataclass
class _RunState:
    prep: object  # harness.run.prepare.Prepared
    executor: object
    report: bool
    progress: bool
    stats: Stats | None = None


def _jobs(r: _RunState) -> bool:
    r.stats = execute_plan(r.prep.plan, r.executor, progress=r.progress)
    return True


def _warm_up_fits(r: _RunState) -> bool:
    # the executor's workers are idle now: they fit the curves and draw the figures
    # (workers that ran jobs get the fits' imports while this process reads the rows)
    from harness.run import executors

    r.executor.warm_up(executors.FIT_IMPORTS)
    return False


def _assemble(r: _RunState) -> bool:
    from harness.assemble import assemble_if_changed
    from harness.run.references import write_agreement

    p, run_dir = r.prep.plan, r.prep.run_dir
    if r.prep.cfg.reference.agreement:
        write_agreement(p)
    if any((run_dir / "rows").glob("*.json")):
        assemble_if_changed(run_dir, submit=r.executor.submit_call)
        from harness.integrands import koksma_hlawka  # analytic renders' KH table

        koksma_hlawka.write(run_dir)
    update_timings(p)
    return True


def _report_step(r: _RunState) -> bool:
    run_dir = r.prep.run_dir
    if r.report:
        from harness.run import executors

        inputs = report_inputs(run_dir)
        if report_stale(run_dir, inputs):
            r.executor.warm_up(executors.REPORT_IMPORTS)  # while this process loads the tables
        build_report_if_stale(run_dir, submit=r.executor.submit_call, inputs=inputs)
        return True
    if (run_dir / "convergence.csv").exists():
        from harness.report import write_headline_csv

        write_headline_csv(run_dir)  # the headline table for every run, also without the page
    return False


#: The steps of :func:`run_experiment` after the run folder is prepared, in order:
#: (phase name, step).  A step returns whether its seconds go into ``Stats.phase_seconds``.
STEPS = (
    ("jobs", _jobs),  # references, then renders (execute_plan)
    ("warm-up", _warm_up_fits),  # idle workers import what the fits need
    ("assemble", _assemble),  # agreement table, results/convergence tables, KH table, timings
    ("report", _report_step),  # index.html when stale (or headline.csv alone)
)


def _clean_run_folder(prep) -> None:
    """Empty it for --overwrite; remove what a killed run left (temp files, unverified renders)."""
    run_dir, p = prep.run_dir, prep.plan
    if prep.empty_first:  # --overwrite of another config's run folder (checked: has run.json)
        import shutil

        for child in run_dir.iterdir():
            if child.name != ".lock":
                shutil.rmtree(child) if child.is_dir() else child.unlink()
    store.remove_tmp_files(run_dir)
    cleanup_cache_tmp(p)
    # other runs may share the cache: elsewhere only temp files no live writer owns
    store.remove_tmp_files(p.cache_dir / "references", min_age=3600)
    store.remove_unverified(run_dir / "renders")  # left by a run killed mid-write


def run_experiment(prep, *, report: bool = True, progress: bool = True, t0: float | None = None) -> Stats:
    """Run a prepared experiment (:func:`harness.run.prepare.prepare`) in its run folder.

    Holds the run folder's lock throughout: cleans the folder, writes its own files
    (:func:`harness.run.prepare.write_run_files`), then runs :data:`STEPS` on one
    executor.  ``Stats.phase_seconds`` gets ``setup`` (from ``t0`` to the first step)
    and each timed step's seconds.  On any exception (Ctrl-C included) the executor
    is killed, so queued fits and figures never start; a full disk is re-raised as
    :class:`harness.resources.DiskFullError` after removing temp files.
    """
    from harness.run import executors
    from harness.run.prepare import write_run_files

    t0 = time.perf_counter() if t0 is None else t0
    run_dir = prep.run_dir
    lock = store.RunLock(run_dir)
    lock.acquire()
    try:
        _clean_run_folder(prep)
        write_run_files(prep.cfg, run_dir)
        r = _RunState(prep=prep, executor=executors.make_executor(prep.cfg.executor), report=report, progress=progress)
        setup_seconds = time.perf_counter() - t0
        try:
            for name, step in STEPS:
                t = time.perf_counter()
                timed = step(r)
                if name == "jobs":  # execute_plan made the stats
                    r.stats.phase_seconds["setup"] = setup_seconds
                if timed:
                    r.stats.phase_seconds[name] = time.perf_counter() - t
        except BaseException as exc:
            r.executor.close(kill=True)  # Ctrl-C: queued fits and figures never start
            full = resources.disk_full(exc)  # a write in this process (reference, tables)
            if full is not None:
                store.remove_tmp_files(run_dir)
                raise full from None
            raise
        r.executor.close()
    finally:
        lock.release()
    return r.stats


def report_inputs(run_dir) -> dict:
    """sha256 of the tables the report is built from."""
    return {n: store.sha256_file(run_dir / n) for n in ("results.csv", "convergence.csv", "reference_agreement.csv")}


def report_stale(run_dir, inputs: dict) -> bool:
    """Whether index.html is missing or older than the CSVs (``inputs``: their sha256s)."""
    return not store.up_to_date(run_dir / "report" / ".built.json", inputs, [run_dir / "index.html"])


def build_report_if_stale(run_dir, submit=None, inputs: dict | None = None) -> None:
    """Build index.html unless it is up to date with results.csv (a fully cached rerun)."""
    stamp_path = run_dir / "report" / ".built.json"
    inputs = inputs if inputs is not None else report_inputs(run_dir)
    if not report_stale(run_dir, inputs):
        return
    from harness.report import build_report

    if not (run_dir / "convergence.csv").exists():
        warnings.warn("report skipped: no convergence.csv (no result rows)", stacklevel=2)
        return
    build_report(run_dir, submit=submit)
    store.write_stamp(stamp_path, inputs, [run_dir / "index.html"])
