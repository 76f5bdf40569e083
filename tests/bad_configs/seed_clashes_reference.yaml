# expect: also a reference batch seed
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
seeds: [0, 1000001]
reference: {spp: 64, batches: 4}
