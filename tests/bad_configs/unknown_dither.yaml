# expect: samplers[0].params.dither: sampler 'sobol': unknown dither 'bluenoise' (allowed: none, blue_noise)
experiment: bad
resolution: 16
scenes:
  - cornell-box
renderers:
  - embree
samplers:
  - {name: sobol, params: {dither: bluenoise}}
spp: [4, 8]
seeds: 2
