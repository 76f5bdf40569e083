"""``samplerbench scenes PATH...``: which Mitsuba XML scenes work on both renderers, and how well.

Example::

    samplerbench scenes ~/scenes/ --size 32 --spp 8192 --batches 8 --workers 2 --out survey/

For each XML scene under the paths (files, or folder trees walked for ``*.xml``;
files other scenes only ``<include>`` are skipped) one row of ``OUT/scenes.csv``:
rendered on each renderer or refused (the one-line reason and the plugin), the
conversion check, embree against Mitsuba on the original file and, where the folder
has Mitsuba's committed references, Mitsuba's render-test statistic
(:mod:`harness.survey`).  ``OUT/index.html`` shows the thumbnails offline;
``OUT/plugins.csv`` and ``plugins.md`` list every plugin and parameter the scenes use
with its status (:mod:`harness.survey.inventory`).  Exit
status: 0; 1 when a scene timed out, hit a bug, or failed the conversion check;
2 on bad input.
"""

from __future__ import annotations

HELP = "say which Mitsuba XML scenes render on both renderers: scenes.csv, checks, an offline page"


def add_arguments(parser) -> None:
    parser.add_argument("paths", nargs="+", metavar="PATH", help="XML scene files or folders (walked)")
    parser.add_argument("--out", default="scenes-survey", help="output folder (default: scenes-survey)")
    parser.add_argument("--size", type=int, default=16, help="image width and height (default: 16)")
    parser.add_argument(
        "--spp", type=int, default=4, help="samples per pixel of each renderer's agreement reference (default: 4)"
    )
    parser.add_argument(
        "--batches", type=int, default=4, help="batches the agreement references are split into (default: 4)"
    )
    parser.add_argument(
        "--check-spp",
        type=int,
        default=4,
        dest="check_spp",
        help="samples per pixel of the conversion check (default: 4)",
    )
    parser.add_argument("--workers", type=int, default=1, help="scenes surveyed at once (default: 1)")
    parser.add_argument(
        "--timeout",
        type=float,
        default=None,
        help="seconds per scene before it is killed and recorded as a timeout "
        "(default: 180 at 16^2 and 4 spp, plus 1 s per 50,000 further samples)",
    )
    parser.add_argument(
        "--no-refs", action="store_true", dest="no_refs", help="skip Mitsuba's render test against committed references"
    )
    parser.add_argument("--no-cache", action="store_true", dest="no_cache", help="recompute every row")
    parser.add_argument("--quiet", action="store_true", help="no progress bar and no per-scene lines")


def _positive(value, key: str, lo: int = 1) -> int:
    from harness import UserError

    if value is None or value < lo:
        raise UserError(f"{key} must be an integer >= {lo}, got {value}", key=key)
    return int(value)


def run(args) -> int:
    from pathlib import Path

    from harness import UserError
    from harness.survey.checks import Settings
    from harness.survey.files import find_scenes

    size = _positive(args.size, "--size")
    batches = _positive(args.batches, "--batches", 2)
    spp = _positive(args.spp, "--spp")
    if spp < batches:
        raise UserError(
            f"--spp {spp} is fewer than --batches {batches}",
            key="--spp",
            allowed="at least one sample per pixel in each batch",
        )
    settings = Settings(
        size=size, check_spp=_positive(args.check_spp, "--check-spp"), spp=spp, batches=batches, refs=not args.no_refs
    )
    workers = _positive(args.workers, "--workers")
    if args.timeout is not None and args.timeout <= 0:
        raise UserError(f"--timeout must be positive, got {args.timeout}", key="--timeout")
    found = find_scenes(args.paths)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UserError(f"{out}: exists and is not a folder", key="--out")
    out.mkdir(parents=True, exist_ok=True)
    if not found.scenes:
        raise UserError(
            "no XML scene under " + ", ".join(args.paths),
            key="PATH",
            allowed="Mitsuba XML scene files or folders holding them",
        )

    from harness.survey.page import scene_lines, summary, write_csv, write_page
    from harness.survey.runner import Survey

    survey = Survey(
        found.scenes,
        found.roots,
        out,
        settings,
        workers=workers,
        timeout=args.timeout,
        progress=not args.quiet,
        use_cache=not args.no_cache,
    )
    rows = survey.run()
    lines = summary(rows, skipped=len(found.included) + len(found.empty))
    csv = write_csv(out / "scenes.csv", rows)
    page = write_page(out, rows, lines)
    import pandas as pd

    from harness import store
    from harness.survey.inventory import inventory, markdown

    plugins = inventory(rows)
    store.write_csv_atomic(out / "plugins.csv", pd.DataFrame(plugins))
    store.write_text_atomic(out / "plugins.md", markdown(plugins))
    print("\n".join(lines))
    if not args.quiet:
        detail = scene_lines(rows)
        if detail:
            print("rendered scenes:")
            print("\n".join(detail))
    print(f"{csv}  {page}  ({survey.cached} of {len(rows)} rows from the cache)")
    bad = [r for r in rows if r.get("status") in ("timeout", "error") or r.get("conversion_ok") is False]
    return 1 if bad else 0
