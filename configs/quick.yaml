# The README's main job: every built-in scene on both renderers, the five core
# samplers, spp 1..64.  A few minutes on 2 cores, HTML report included:
#   samplerbench run configs/quick.yaml
experiment: quick
description: Built-in scenes, both renderers, random/fixed/stratified/halton/sobol at 1-64 spp.
resolution: 32
scenes:
  - cornell-box
  - soft-shadow
  - checker-plane
renderers:
  - embree
  - {name: mitsuba, variant: llvm_ad_rgb}
samplers:
  - random
  - fixed
  - stratified
  - {name: halton, params: {randomization: owen}}
  - sobol
spp: {min: 1, max: 64, factor: 2}
seeds: 8
reference:
  spp: 2048
  batches: 8
