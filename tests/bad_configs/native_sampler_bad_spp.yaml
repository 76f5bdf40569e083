# expect: mitsuba:ldsampler cannot take spp 1
experiment: bad
resolution: 16
scenes:
  - cornell-box
renderers:
  - mitsuba
samplers:
  - random
  - mitsuba:ldsampler
spp: [1, 2, 4]
seeds: 2
reference: {spp: 64, batches: 4}
