# The README's main job: every built-in scene on both renderers, the five core
# samplers, spp 1..64.  A few minutes on 2 cores, HTML report included:
#   samplerbench run configs/quick.yaml
experiment: quick
description: Built-in scenes, both renderers, random/fixed/stratified/halton/sobol at 1-64 spp.
resolution: 32
# The scenes of the richer materials (veach-mis, dof, env-glossy, glass) are in full.yaml,
# not here: each would add about a third to this run.  Render cost of an spp 1..64
# sweep at 32^2 relative to cornell-box (process CPU seconds, one thread, one process,
# median of 3; embree / mitsuba): soft-shadow 0.28 / 0.54, checker-plane 0.25 / 0.57,
# dof 0.59 / 0.88, env-glossy 0.93 / 0.94, glass 0.94 / 0.74, veach-mis 1.30 / 1.18;
# the cheapest, dof, adds ~40 % of this run's render time and a third of its metrics rows.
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
