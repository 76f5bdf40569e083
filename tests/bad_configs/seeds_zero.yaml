# expect: seeds must be a positive count
experiment: bad
resolution: 16
scenes:
  - cornell-box
renderers:
  - embree
samplers:
  - random
  - {name: halton, params: {randomization: owen}}
spp: [1, 2, 4]
seeds: 0
reference: {spp: 64, batches: 4}
