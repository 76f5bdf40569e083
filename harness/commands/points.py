"""``samplerbench points``: print a sampler's points for one pixel and their discrepancy.

Example::

    samplerbench points halton --param randomization=owen --spp 64 --dims 0,1 --png h.png

Prints one line per sample (index and the requested dimensions), then the L2-star
discrepancy (Warnock) and, for 1 or 2 dimensions and N <= 4096, the exact star
discrepancy.  ``--png`` writes a scatter plot (first two dimensions; matplotlib).
"""

from __future__ import annotations

HELP = "print or plot a sampler's points and their discrepancy"


def add_arguments(parser) -> None:
    parser.add_argument("sampler", help="sampler name (see `samplerbench points --list`)", nargs="?")
    parser.add_argument("--list", action="store_true", help="list the sampler names and exit")
    parser.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="sampler parameter, e.g. randomization=owen (repeatable)",
    )
    parser.add_argument("--seed", type=int, default=0, help="sampler seed (default 0)")
    parser.add_argument("--spp", type=int, default=64, help="number of points = samples per pixel (default 64)")
    parser.add_argument("--pixel", type=int, default=0, help="flat pixel id y*width+x (default 0)")
    parser.add_argument("--dims", default="0,1", help="comma-separated dimensions (default 0,1)")
    parser.add_argument("--quiet", action="store_true", help="print only the discrepancies")
    parser.add_argument("--png", metavar="PATH", help="write a scatter plot of the first two dimensions")


def _parse_params(items):
    # one parser for --param everywhere (YAML scalars, as `samplerbench render` does)
    from harness.commands.render import parse_params

    return parse_params(items)


def _parse_dims(text):
    from harness import UserError

    try:
        dims = [int(t) for t in text.split(",") if t.strip()]
    except ValueError:
        dims = []
    if not dims or min(dims) < 0:
        raise UserError(
            f"--dims {text!r} must be comma-separated non-negative integers", key="--dims", allowed="e.g. 0,1"
        )
    return dims


def run(args) -> int:
    import warnings

    import numpy as np

    import samplers
    from harness import UserError
    from samplers import analysis

    if args.list or not args.sampler:
        print("\n".join(samplers.names()))
        return 0 if args.list else 2
    dims = _parse_dims(args.dims)
    if args.spp < 1:
        raise UserError(f"--spp {args.spp} must be a positive integer", key="--spp")
    if args.pixel < 0 or args.pixel >= 2**32:
        raise UserError(f"--pixel {args.pixel} must be in [0, 2^32)", key="--pixel")
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            s = samplers.create(args.sampler, seed=args.seed, spp=args.spp, **_parse_params(args.param))
    except ValueError as exc:
        if isinstance(exc, samplers.SamplerError):
            raise
        raise UserError(str(exc), key="--seed/--spp") from None
    n = args.spp
    pixel = np.full(n, args.pixel, dtype=np.uint32)
    index = np.arange(n, dtype=np.uint32)
    pts = np.stack([s.sample(pixel, index, d) for d in dims], axis=1)
    for w in caught:
        print(f"# warning: {w.message}")
    print(f"# {s!r} pixel={args.pixel} dims={dims}")
    if not args.quiet:
        print("index\t" + "\t".join(f"dim{d}" for d in dims))
        for i in range(n):
            print(f"{i}\t" + "\t".join(f"{v:.7f}" for v in pts[i]))
    l2 = analysis.l2_star_discrepancy(pts)
    print(f"l2_star_discrepancy\t{l2:.6g}")
    if pts.shape[1] <= 2 and n <= 4096:
        print(f"star_discrepancy\t{analysis.star_discrepancy(pts):.6g}")
    if pts.shape[1] >= 2:
        dev = analysis.elementary_intervals(pts[:, :2], int(np.log2(n))) if n & (n - 1) == 0 else None
        if dev is not None:
            print(f"elementary_intervals_max_deviation\t{int(dev.max())}")
    if args.png:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(4.5, 4.5), dpi=120)
        y = pts[:, 1] if pts.shape[1] > 1 else np.zeros(n)
        ax.scatter(pts[:, 0], y, s=max(2, 400 / np.sqrt(n)), c=np.arange(n), cmap="viridis", lw=0)
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1)
        ax.set_aspect("equal")
        ax.set_xlabel(f"dim {dims[0]}")
        ax.set_ylabel(f"dim {dims[1]}" if len(dims) > 1 else "")
        ax.set_title(f"{s.name} {s.params or ''} N={n} (L2*={l2:.3g})", fontsize=8)
        fig.tight_layout()
        fig.savefig(args.png)
        plt.close(fig)
        print(f"# wrote {args.png}")
    return 0
