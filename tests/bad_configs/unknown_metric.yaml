# expect: unknown metric 'psnrr'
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
seeds: 2
reference: {spp: 64, batches: 4}
metrics: [rmse, psnrr]
