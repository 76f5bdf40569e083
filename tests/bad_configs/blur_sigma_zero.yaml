# expect: metrics.blur_sigma: blur_sigma must be a number of pixels > 0 (allowed: e.g. 0.5, 1, 2), got 0
experiment: bad
resolution: 16
scenes:
  - cornell-box
renderers:
  - embree
samplers:
  - random
metrics: {blur_sigma: 0}
spp: [4, 8]
seeds: 2
