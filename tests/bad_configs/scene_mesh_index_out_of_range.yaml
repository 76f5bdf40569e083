# expect: vertex index out of range
experiment: bad
resolution: 16
scenes:
  - scenes/mesh-index-out-of-range.yaml
renderers: [embree]
samplers: [random]
spp: [1, 2]
seeds: 2
reference: {spp: 64, batches: 4}
