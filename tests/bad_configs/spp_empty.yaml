# expect: spp needs at least one level
experiment: bad
resolution: 16
scenes:
  - cornell-box
renderers:
  - embree
samplers:
  - random
  - {name: halton, params: {randomization: owen}}
spp: []
seeds: 2
reference: {spp: 64, batches: 4}
