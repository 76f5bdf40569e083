# The lecture's comparison (seed notes, "fixed random sequence"): the Cornell box at
# 10 paths per pixel, stratified vs Halton/QMC vs one fixed random sequence reused in
# every pixel, on both renderers.  Independent random sampling is the baseline row.
experiment: seed-figure
description: Cornell box at 10 paths per pixel - stratified vs Halton/Sobol vs fixed random sequence.
resolution: 128
scenes:
  - cornell-box
renderers:
  - embree
  - {name: mitsuba, variant: llvm_ad_rgb}
samplers:
  - random
  - fixed
  - stratified
  - {name: halton, params: {randomization: owen}}
  - {name: halton_fixed, label: halton-unrandomized}
  - sobol
spp: [10]
seeds: 16
reference:
  spp: 4096
  batches: 8
