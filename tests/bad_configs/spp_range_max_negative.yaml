# expect: spp.max
experiment: bad
resolution: 16
scenes:
  - cornell-box
renderers:
  - embree
samplers:
  - random
  - {name: halton, params: {randomization: owen}}
spp: {min: 1, max: -8}
seeds: 2
reference: {spp: 64, batches: 4}
