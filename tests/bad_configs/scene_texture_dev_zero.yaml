# expect: not a regular file
# a device that never ends
experiment: bad
resolution: 16
scenes:
  - scenes/texture-dev-zero.yaml
renderers: [embree]
samplers: [random]
spp: [1, 2]
seeds: 2
reference: {spp: 64, batches: 4}
