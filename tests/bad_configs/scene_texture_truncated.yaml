# expect: image file is truncated
experiment: bad
resolution: 16
scenes:
  - scenes/texture-truncated.yaml
renderers: [embree]
samplers: [random]
spp: [1, 2]
seeds: 2
reference: {spp: 64, batches: 4}
