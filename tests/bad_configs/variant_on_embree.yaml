# expect: 'variant' only applies to the mitsuba renderer
experiment: bad
resolution: 16
scenes:
  - cornell-box
renderers:
  - {name: embree, variant: llvm_ad_rgb}
samplers:
  - random
  - {name: halton, params: {randomization: owen}}
spp: [1, 2, 4]
seeds: 2
reference: {spp: 64, batches: 4}
