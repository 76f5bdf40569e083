"""``samplerbench`` command line: one sub-command module each under harness/commands.

Each command module defines ``HELP`` (one line), ``add_arguments(parser)`` and
``run(args) -> int``.  Modules are imported lazily when their command runs, so
``samplerbench --help`` never imports Mitsuba.  User errors
(:class:`harness.UserError`, :class:`samplers.SamplerError`) print one line to
stderr and exit 2; no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# command name -> (module, one-line help). Help is duplicated here so that building the
# parser does not import every command's dependencies.
COMMANDS = {
    "run": ("harness.commands.run", "run an experiment from a YAML config (renders, metrics, report)"),
    "render": ("harness.commands.render", "render one image with one renderer and sampler"),
    "report": ("harness.commands.report", "(re)build results.csv, convergence.csv and index.html of a run folder"),
    "figures": ("harness.commands.figures", "draw the report's plots as paper/slide figures with a figures.tex"),
    "check": ("harness.commands.check", "compare a run's convergence rates with a baseline (exit 1 on regression)"),
    "compare": (
        "harness.commands.compare",
        "compare two run folders: check table (B against A) and both runs' curves overlaid (HTML)",
    ),
    "baseline": ("harness.commands.baseline", "write a baseline JSON of convergence rates from a run folder"),
    "points": ("harness.commands.points", "print or plot a sampler's points and their discrepancy"),
    "schema": ("harness.commands.schema", "print the experiment config JSON Schema"),
    "check-sampler": (
        "harness.commands.check_sampler",
        "run the sampler contract suite on any sampler (exit 1 on failure)",
    ),
    "scenes": (
        "harness.commands.scenes",
        "say which Mitsuba XML scenes render on both renderers: scenes.csv, checks, an offline page",
    ),
    "bench": ("harness.commands.bench", "run a benchmark from benchmarks/ (samplers, tracer, mitsuba, harness)"),
}


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The argument parser; with ``command``, only that sub-command's arguments are added.

    Other commands' modules are then not imported: their ``add_arguments`` may import
    what they need for defaults (``check`` imports :mod:`harness.stats.check`, and numpy with
    it), which a ``run`` refused for its config's YAML limits should not wait for.
    """
    parser = argparse.ArgumentParser(prog="samplerbench", description=__doc__.splitlines()[0])
    parser.add_argument("--debug", action="store_true", help="show tracebacks of user errors (e.g. a plugin's)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (modname, help_) in COMMANDS.items():
        p = sub.add_parser(name, help=help_, description=help_)
        p.set_defaults(_module=modname)
        if command is not None and name != command:
            continue
        try:
            mod = importlib.import_module(modname)
        except ModuleNotFoundError as exc:
            if exc.name != modname:
                raise
            continue  # command not built yet
        mod.add_arguments(p)
    return parser


def _sampler_error():
    """``samplers.SamplerError`` if the samplers were imported (else nothing raised one).

    Evaluated only when an exception is being matched, so a command that fails before
    it needs the samplers (a config refused by its YAML limits) never imports numpy.
    """
    from harness import UserError

    mod = sys.modules.get("samplers")
    return mod.SamplerError if mod is not None else UserError


def main(argv: list[str] | None = None) -> int:
    from harness import UserError

    words = sys.argv[1:] if argv is None else argv
    # the command is the first word that is not an option (--debug takes no value)
    command = next((w for w in words if not w.startswith("-")), None)
    parser = build_parser(command if command in COMMANDS else None)
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    try:
        # Before anything imports drjit: choose a working libLLVM (see harness/llvm.py).
        from harness.llvm import ensure_llvm

        ensure_llvm()
    except UserError:
        pass  # only Mitsuba needs it; its renderer repeats the check and reports the hint
    try:
        mod = importlib.import_module(args._module)
        return int(mod.run(args) or 0)
    except (UserError, _sampler_error()) as exc:
        if args.debug:
            raise
        print(f"samplerbench {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        # a path the user named is a folder, unreadable, unwritable, on a full disk...:
        # one line naming the file, like every other user error (writes are atomic, so
        # nothing already written was damaged)
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        print(f"samplerbench {args.command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        # a run stops at once: its finished jobs are on disk (atomic writes) and the fits
        # and report are not assembled from a partial matrix; a rerun resumes
        hint = "; finished jobs are kept, rerun to resume" if args.command == "run" else ""
        print(f"samplerbench {args.command}: interrupted{hint}", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
