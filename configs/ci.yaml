# CI regression run: small but real (2 cores, a few minutes including references).
# `samplerbench run configs/ci.yaml` then `samplerbench check` against the baseline.
experiment: ci
description: Regression check of convergence rates on two small scenes.
resolution: 32
scenes:
  - cornell-box
  - checker-plane
renderers:
  - embree
samplers:
  - random
  - fixed
  - stratified
  - {name: halton, params: {randomization: owen}}
spp: {min: 4, max: 64, factor: 2}
seeds: 3
reference:
  spp: 2048
  batches: 8
executor:
  kind: local
