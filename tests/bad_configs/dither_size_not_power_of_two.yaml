# expect: samplers[0].params.dither_size: sampler 'pmj02': dither_size must be a power of two, got 48 (allowed: 4, 8, 16, ..., 256)
experiment: bad
resolution: 16
scenes:
  - cornell-box
renderers:
  - embree
samplers:
  - {name: pmj02, params: {dither: blue_noise, dither_size: 48}}
spp: [4, 8]
seeds: 2
