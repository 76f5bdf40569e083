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
samplers:
  - random
  - fixed
  - stratified
  - {name: halton, params: {randomization: owen}}
  - {name: sobol, renderers: [analytic]}
  - {name: halton_fixed, renderers: [analytic]}
spp: {min: 4, max: 64, factor: 2}
seeds: 8
reference:
  spp: 2048
  batches: 8
executor:
  kind: local
