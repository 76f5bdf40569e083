# The full study: every shared sampler and randomization, Mitsuba's native samplers
# as comparison rows (mitsuba only), spp 1..1024 at 256x256.  Hours on a laptop;
# meant for a workstation or a Dask cluster:
#   samplerbench run configs/full.yaml --scheduler tcp://HOST:8786
experiment: full
description: Every sampler, both renderers, spp 1-1024, 256x256.
resolution: 256
scenes:
  - cornell-box
  - soft-shadow
  - checker-plane
  - veach-mis
  - dof
  - env-glossy
  - glass
  - material-preview
renderers:
  - embree
  - {name: mitsuba, variant: llvm_ad_rgb}
samplers:
  - random
  - fixed
  - stratified
  - {name: halton, params: {randomization: none}}
  - {name: halton, params: {randomization: rotation}}
  - {name: halton, params: {randomization: permute}}
  - {name: halton, params: {randomization: owen}}
  - halton_fixed
  - sobol
  - pmj02
  - zsobol
  - lattice
  - padded_sobol
  - pmj02bn
  # blue-noise dithered sampling (one point set per image, shifted per pixel by a mask)
  - {name: sobol, params: {dither: blue_noise}, label: sobol-dithered}
  - {name: pmj02bn, params: {dither: blue_noise}, label: pmj02bn-dithered}
  - {name: "mitsuba:independent", renderers: [mitsuba]}
  - {name: "mitsuba:stratified", renderers: [mitsuba], spp: [1, 4, 16, 64, 256, 1024]}
  - {name: "mitsuba:orthogonal", renderers: [mitsuba], spp: [4, 9, 25, 49, 121, 289, 961]}
  # Mitsuba's native samplers take only some sample counts (it would round others)
  - {name: "mitsuba:multijitter", renderers: [mitsuba], spp: [1, 2, 4, 8, 16, 64, 256, 1024]}
  - {name: "mitsuba:ldsampler", renderers: [mitsuba], spp: [4, 16, 64, 256, 1024]}
spp: {min: 1, max: 1024, factor: 2}
seeds: 16
reference:
  spp: 16384
  batches: 16
