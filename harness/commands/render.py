"""``samplerbench render``: one image with one renderer and sampler.

Example::

    samplerbench render --scene cornell-box --renderer embree --sampler halton \\
        --param randomization=owen --spp 64 --seed 0 --resolution 128 -o out.exr --png out.png
"""

from __future__ import annotations

HELP = "render one image with one renderer and sampler"


def add_arguments(parser) -> None:
    parser.add_argument("--scene", required=True, help="built-in scene name or a scene YAML file")
    parser.add_argument("--renderer", default="embree", help="embree | mitsuba | analytic (default: embree)")
    parser.add_argument(
        "--sampler", default="random", help="shared sampler name (samplers.names()) or mitsuba:<plugin>"
    )
    parser.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="sampler parameter (repeatable); values parsed as YAML scalars",
    )
    parser.add_argument("--spp", type=int, default=16, help="samples per pixel (default: 16)")
    parser.add_argument("--seed", type=int, default=0, help="sampler seed (default: 0)")
    parser.add_argument(
        "--resolution", default=None, metavar="W[xH]", help="override the scene's resolution (one number: square)"
    )
    parser.add_argument(
        "--max-depth",
        type=int,
        default=None,
        dest="max_depth",
        help="override the integrator's max_depth (-1: unbounded)",
    )
    parser.add_argument(
        "--rr-depth", type=int, default=None, dest="rr_depth", help="override the integrator's rr_depth"
    )
    parser.add_argument("--variant", default=None, help="Mitsuba variant (renderer mitsuba only)")
    parser.add_argument("--threads", type=int, default=None, help="threads for the renderer")
    parser.add_argument("-o", "--output", required=True, help="output EXR path")
    parser.add_argument("--png", default=None, help="also write an sRGB PNG preview")
    parser.add_argument("--exposure", type=float, default=0.0, help="PNG exposure in stops")


def parse_resolution(text: str | None):
    """``"W"`` or ``"WxH"`` -> int or (W, H); raises UserError naming ``--resolution``."""
    from harness import UserError

    if text is None:
        return None
    parts = text.lower().split("x")
    try:
        nums = [int(p) for p in parts]
    except ValueError:
        nums = []
    if len(nums) not in (1, 2) or any(n < 1 for n in nums):
        raise UserError(
            f"invalid resolution {text!r}",
            key="--resolution",
            allowed="W or WxH with positive integers, e.g. 256 or 320x240",
        )
    return nums[0] if len(nums) == 1 else (nums[0], nums[1])


def parse_params(items: list[str]) -> dict:
    """``["k=v", ...]`` -> dict with YAML-parsed scalar values (:func:`harness.values.sampler_params`)."""
    from harness.values import sampler_params

    return sampler_params(list(items), what="--param")


def run(args) -> int:
    from harness import UserError
    from harness.images import write_exr, write_png
    from harness.renderers import get_renderer
    from harness.scenes import load_scene

    if args.spp < 1:
        raise UserError(f"spp must be a positive integer, got {args.spp}", key="--spp")
    if args.seed < 0:
        raise UserError(f"seed must be non-negative, got {args.seed}", key="--seed")
    if args.renderer == "analytic":  # its scenes are integrands (harness.integrands)
        from harness.renderers.analytic import load_cli_scene

        scene = load_cli_scene(args.scene, parse_resolution(args.resolution), args.max_depth, args.rr_depth)
    else:
        scene = load_scene(
            args.scene, resolution=parse_resolution(args.resolution), max_depth=args.max_depth, rr_depth=args.rr_depth
        )
    options = {}
    if args.threads is not None:
        options["threads"] = args.threads
    if args.variant is not None:
        if args.renderer != "mitsuba":
            raise UserError("--variant applies to --renderer mitsuba only", key="--variant")
        options["variant"] = args.variant
    renderer = get_renderer(args.renderer, **options)
    if not renderer.supports_sampler(args.sampler):
        import samplers

        raise UserError(
            f"renderer {args.renderer!r} does not support sampler {args.sampler!r}",
            key="--sampler",
            allowed=", ".join(samplers.names()),
        )
    image = renderer.render(scene, args.sampler, parse_params(args.param), args.spp, args.seed)
    meta = dict(image.metadata)
    meta.setdefault("nan_count", image.nan_count)
    meta["render_seconds"] = image.render_seconds
    write_exr(args.output, image.pixels, meta)
    if args.png:
        write_png(args.png, image.pixels, exposure=args.exposure)
    msg = (
        f"{args.output}: {scene.name} {scene.camera.width}x{scene.camera.height} "
        f"{args.renderer}/{args.sampler} spp={args.spp} seed={args.seed} "
        f"in {image.render_seconds:.2f} s"
    )
    if image.nan_count:
        msg += f"; {image.nan_count} NaN/Inf samples excluded"
    print(msg)
    return 0
