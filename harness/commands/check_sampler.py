"""``samplerbench check-sampler``: run the sampler contract against any sampler.

Examples::

    samplerbench check-sampler halton --params randomization=owen
    samplerbench check-sampler mypkg.samplers:BlueNoise --params tile=64
    samplerbench check-sampler points --params file=tiles.npz --spp 64

The suite is :class:`samplers.contract.SamplerContract`, the one the built-ins pass in
``tests/test_samplers.py``: values in [0, 1), purity across batch splits, numpy = Dr.Jit
bit for bit (also inside a Dr.Jit loop), uniform marginals, no correlation between
dimensions, stratification where claimed, nestedness and randomization as declared.
Prints one row per check (pass / FAIL / n/a and the reason); exits 1 if any check fails,
2 if the sampler cannot be loaded or constructed.  The statistical checks' false-fail
rate and power are measured by ``python -m samplers.contract_rates`` (docs/SAMPLERS.md).
"""

from __future__ import annotations

HELP = "run the sampler contract suite against a built-in or third-party sampler (exit 1 on failure)"


def add_arguments(parser) -> None:
    parser.add_argument("sampler", help="a sampler name, an entry-point plugin, or 'package.module:Class'")
    parser.add_argument(
        "--params",
        action="append",
        nargs="+",
        default=[],
        metavar="KEY=VALUE",
        help="sampler parameters, e.g. --params randomization=owen (repeatable)",
    )
    parser.add_argument(
        "--spp",
        type=int,
        default=256,
        help="samples per pixel of the statistical checks (default 256; at most a points file's)",
    )
    parser.add_argument("--pixels", type=int, default=64, help="pixels of the statistical checks (default 64)")
    parser.add_argument(
        "--seed",
        type=int,
        default=3,
        help="sampler seed of the statistical checks (default 3; the rate check uses seed+4)",
    )


def run(args) -> int:
    import warnings

    from harness import UserError
    from harness.commands.render import parse_params
    from samplers import contract

    if args.spp < 1 or args.pixels < 1:
        raise UserError(f"--spp {args.spp} and --pixels {args.pixels} must be positive", key="--spp")
    if not 0 <= args.seed < 2**32 - 4:
        raise UserError(f"--seed {args.seed} is not a 32-bit seed", key="--seed", allowed="0 <= seed < 2^32 - 4")
    params = parse_params([item for group in args.params for item in group])
    spp, pixels, shared = contract.check_sizes(args.sampler, params, args.spp, args.pixels, args.seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        results = contract.run_contract(args.sampler, params, spp=args.spp, n_pixels=args.pixels, seed=args.seed)
    width = max(len(r.check) for r in results) - len("test_")
    note = " (one point set in every pixel: one pixel checked)" if shared else ""
    print(f"# check-sampler {args.sampler} params={params} seed={args.seed} spp={spp} pixels={pixels}{note}")
    print(f"{'check':<{width}}  {'result':<6}  reason")
    for r in results:
        print(f"{r.check[len('test_') :]:<{width}}  {r.status:<6}  {r.reason}".rstrip())
    failed = [r for r in results if r.status == "FAIL"]
    n_pass = sum(r.status == "pass" for r in results)
    print(f"# {n_pass} passed, {len(failed)} failed, {len(results) - n_pass - len(failed)} not applicable")
    return 1 if failed else 0
