# CI regression run: small but real (2 cores, a few minutes including references).
# `samplerbench run configs/ci.yaml` then `samplerbench check` against the baseline.
experiment: ci
description: Regression check of convergence rates on two small scenes and two integrands with known answers.
resolution: 32
scenes:
  - cornell-box
  - checker-plane
  # analytic renderer: known integrals, exact references (rates on known answers guarded)
  - {integrand: gaussian-2d, resolution: 16}
  - {integrand: disk-2d, resolution: 16}
renderers:
  - embree
  - analytic
  # Mitsuba 3 through the shared-sampler bridge: its random curves are checked like the
  # others (per-level log MSE, slope), statistically, never bit for bit (LLVM's code and
  # so the last bits differ between CPUs)
  - {name: mitsuba, variant: llvm_ad_rgb}
samplers:
  - random
  - {name: fixed, renderers: [embree, analytic]}
  - {name: stratified, renderers: [embree, analytic]}
  - {name: halton, params: {randomization: owen}, renderers: [embree, analytic]}
  - {name: sobol, renderers: [analytic]}
  - {name: halton_fixed, renderers: [analytic]}
spp: {min: 4, max: 64, factor: 2}
seeds: 8
reference:
  # 1024 (was 2048): pays for the Mitsuba curves; its noise is 0.4-9 % of random's MSE
  # at 4-64 spp (up to ~56 % of stratified/halton's at 64 spp on cornell-box, noted in
  # convergence.csv as > 25 %) and is subtracted (mse_corrected, relmse)
  spp: 1024
  batches: 8
executor:
  kind: local
