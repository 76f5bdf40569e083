# expect: spp[1]: Input should be a valid integer
experiment: bad
resolution: 16
scenes:
  - cornell-box
renderers:
  - embree
samplers:
  - random
  - {name: halton, params: {randomization: owen}}
spp: [1, two, 4]
seeds: 2
reference: {spp: 64, batches: 4}
