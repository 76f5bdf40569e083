"""The shared reference cache under concurrency: one builder per entry, damage reported.

Several runs (even of different experiments) may share ``<cache>/references``.  Each
entry ``<cache_hash>`` (batch images, mean, variance, metadata) is built by at most one
process at a time: the builder holds an exclusive ``flock`` on
``<cache>/references/.<cache_hash>.lock`` from before its first batch until the entry is
written.  A run that finds the lock taken does not render that reference; it waits for
the lock, then verifies the entry the other run wrote (sha256 of mean and variance
against the metadata, :func:`harness.store.verify_cached_reference`) and uses it, or
builds it itself if the other run died (the kernel drops a dead holder's lock, even
after SIGKILL).  Every file of an entry is written by temp file + rename and the
metadata last, so a reader never sees a half-written image that verifies.

``flock`` is advisory and local to one machine's kernel (on NFS it is emulated with
POSIX locks by Linux); Dask workers on other machines never build entries, only this
process's plan decides who renders the batches.

An entry that exists but does not verify (truncated, bit-flipped, metadata missing) is
*damaged*: :func:`damage` says why, the driver warns and rebuilds it.
"""

from __future__ import annotations

from pathlib import Path

from harness import store


class EntryLock(store.FileLock):
    """Exclusive, non-blocking lock on one reference cache entry (:class:`harness.store.FileLock`)."""

    def __init__(self, cache_dir, cache_hash: str):
        super().__init__(Path(cache_dir) / "references" / f".{cache_hash}.lock")


def damage(cache_dir, cache_hash: str) -> str | None:
    """Why an existing cache entry does not verify, or None (absent, or it verifies).

    An entry "exists" once its metadata or its mean image does: a metadata file that
    does not parse, a mean or variance image missing or whose sha256 differs from the
    metadata's (a truncated or modified file) is damage.
    """
    p = store.cache_reference_paths(cache_dir, cache_hash)
    if not p["meta"].exists() and not p["mean"].exists():
        return None
    meta = store.read_json(p["meta"])
    if not meta:
        return "its metadata is missing or unreadable"
    if meta.get("key") != cache_hash:
        return "its metadata names another entry"
    images = (("mean", "mean_sha256"), ("var", "var_sha256")) + (
        (("half", "half_sha256"),) if meta.get("half_sha256") else ()
    )
    for name, field in images:
        sha = store.sha256_file(p[name])
        if sha is None:
            return f"its {name} image is missing"
        if sha != meta.get(field):
            size = p[name].stat().st_size
            return f"its {name} image ({size} bytes) does not match its sha256 (truncated or modified)"
    return None
