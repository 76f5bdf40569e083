# expect: spp[0]: Input should be greater than 0
experiment: bad
resolution: 16
scenes:
  - cornell-box
renderers:
  - embree
samplers:
  - random
  - {name: halton, params: {randomization: owen}}
spp: [0, 2, 4]
seeds: 2
reference: {spp: 64, batches: 4}
