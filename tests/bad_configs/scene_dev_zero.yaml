# expect: not a regular file
experiment: bad
resolution: 16
scenes:
  - /dev/zero
renderers: [embree]
samplers: [random]
spp: [1, 2]
seeds: 2
reference: {spp: 64, batches: 4}
