"""A small but real run folder for the report tests, made without the runner.

A "toy renderer" integrates a known 2D radiance function (a linear ramp plus a slanted
step edge) over each pixel with the shared samplers (dims 0-1 = position in the pixel,
box filter), so the renders have genuine Monte Carlo error; the reference is a
batch-means estimate with the ``random`` sampler.  The metric columns are computed
here with their documented definitions, convergence slopes by least squares over all
seeds.  The layout matches the run folder of docs/ARCHITECTURE.md, so the report cannot tell it from
a run of ``samplerbench run``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

import samplers
from harness.images import luminance, write_exr

W = H = 32
SCENE = "toy-edge"
RENDERERS = ("toy_a", "toy_b")
SAMPLERS = ("random", "fixed", "stratified")
SPPS = (4, 16, 64)
SEEDS = (0, 1, 2)
REF_BATCHES, REF_SPP = 8, 2048
# expected MSE rates of each sampler on a pixel-integrand with one edge (theory ranges)
EXPECTED = {"random": (-1.1, -0.9), "fixed": (-1.1, -0.9), "stratified": (-1.6, -1.4)}


def radiance(x, y):
    """Known radiance in pixel units: ramp in x plus a step above a slanted edge."""
    v = 0.15 + 0.7 * x / W + 0.6 * (y > 0.35 * H + 0.3 * x)
    return v[..., None] * np.array([1.0, 0.8, 0.6])


def toy_render(name, seed, spp, offset=0):
    s = samplers.create(name, seed=seed, spp=spp)
    pix = np.repeat(np.arange(W * H, dtype=np.uint32), spp)
    idx = np.tile(np.arange(spp, dtype=np.uint32), W * H) + np.uint32(offset)
    uv = np.asarray(s.sample_2d(pix, idx, 0), dtype=np.float64)
    x = (pix % W) + uv[:, 0]
    y = (pix // W) + uv[:, 1]
    return radiance(x, y).reshape(H * W, spp, 3).mean(axis=1).reshape(H, W, 3).astype(np.float32)


def toy_reference(seed_base):
    batches = np.stack([toy_render("random", seed_base + b, REF_SPP // REF_BATCHES) for b in range(REF_BATCHES)])
    mean = batches.mean(axis=0)
    var = batches.var(axis=0, ddof=1) / REF_BATCHES  # batch-means variance of the mean
    return mean.astype(np.float32), var.astype(np.float32)


def _fit(spp, err):
    """OLS slope of log err on log spp with a 95% t-interval."""
    from scipy import stats

    x, y = np.log(spp), np.log(err)
    res = stats.linregress(x, y)
    t = stats.t.ppf(0.975, len(x) - 2)
    return res.slope, res.slope - t * res.stderr, res.slope + t * res.stderr, res.rvalue**2


def make_run(run_dir: Path, renderers=RENDERERS, sampler_list=SAMPLERS) -> Path:
    import pandas as pd
    import yaml
    from skimage.metrics import structural_similarity

    from harness.metrics import REF_NOISE_MAX_SHARE, artifacts

    run_dir = Path(run_dir)
    rows = []
    for ri, r in enumerate(renderers):
        ref, var = toy_reference(1000 * (ri + 1))  # independent references per renderer
        write_exr(run_dir / "references" / SCENE / f"{r}.exr", ref, {"image": "mean"})
        write_exr(run_dir / "references" / SCENE / f"{r}.var.exr", var, {"image": "var_of_mean"})
        floor = float(var.mean())
        for lab in sampler_list:
            for spp in SPPS:
                for seed in SEEDS:
                    img = toy_render(lab, seed + 17 * ri, spp)
                    rel = f"renders/{SCENE}/{r}/{lab}/spp{spp}-seed{seed}.exr"
                    write_exr(run_dir / rel, img, {"sampler": lab, "spp": spp, "seed": seed})
                    d = img.astype(np.float64) - ref
                    mse = float(np.mean(d * d))
                    err = luminance(d)
                    st = artifacts.artifact_stats(err, seed=seed, keep_null=False)
                    rows.append(
                        dict(
                            version=1,
                            scene=SCENE,
                            renderer=r,
                            renderer_name=r,
                            renderer_version="toy-1",
                            sampler=lab,
                            sampler_name=lab,
                            sampler_params="{}",
                            spp=spp,
                            seed=seed,
                            exr=rel,
                            width=W,
                            height=H,
                            mse=mse,
                            rmse=np.sqrt(mse),
                            mse_corrected=mse - floor,
                            relmse=float(np.mean(d * d / (ref.astype(np.float64) ** 2 + 1e-2))),
                            ssim=float(structural_similarity(luminance(img), luminance(ref), data_range=1.6)),
                            spectral_flatness=st["spectral_flatness"],
                            lowfreq_ratio=st["lowfreq_ratio"],
                            autocorr_lag1=st["autocorr_lag1"],
                            moran_z=st["moran_z"],
                            peak_score=st["peak_score"],
                            artifact_flag=st["artifact_flag"],
                            reference_noise_flag=floor / mse > REF_NOISE_MAX_SHARE,
                            nan_count=0,
                            render_seconds=0.01,
                            samples_per_second=W * H * spp / 0.01,
                        )
                    )
    res = pd.DataFrame(rows)
    conv = []
    for (r, lab), g in res.groupby(["renderer", "sampler"], sort=False):
        for metric in ("mse", "rmse"):
            slope, lo, hi, r2 = _fit(g["spp"].to_numpy(float), g[metric].to_numpy(float))
            k = 0.5 if metric == "rmse" else 1.0
            elo, ehi = (k * EXPECTED[lab][0], k * EXPECTED[lab][1])
            verdict = "as expected" if hi >= elo and lo <= ehi else ("slower" if lo > ehi else "faster")
            top = g[g["spp"] == g["spp"].max()]
            conv.append(
                dict(
                    version=1,
                    scene=SCENE,
                    renderer=r,
                    sampler=lab,
                    metric=metric,
                    slope=slope,
                    slope_lo=lo,
                    slope_hi=hi,
                    r2=r2,
                    expected_lo=elo,
                    expected_hi=ehi,
                    verdict=verdict,
                    artifact_flag=bool(top["artifact_flag"].any()),
                )
            )
    res.to_csv(run_dir / "results.csv", index=False)
    pd.DataFrame(conv).to_csv(run_dir / "convergence.csv", index=False)
    (run_dir / "machine.json").write_text(
        json.dumps({"version": 1, "versions": {"samplerbench": "0.1.0"}, "git": {"commit": "0" * 40}})
    )
    (run_dir / "config.yaml").write_text(
        yaml.safe_dump(
            {
                "experiment": "toy",
                "scenes": [SCENE],
                "renderers": list(renderers),
                "samplers": list(sampler_list),
                "spp": list(SPPS),
                "seeds": list(SEEDS),
            }
        )
    )
    return run_dir
