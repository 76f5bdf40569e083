# expect: mesh file is empty
experiment: bad
resolution: 16
scenes:
  - scenes/mesh-empty.yaml
renderers: [embree]
samplers: [random]
spp: [1, 2]
seeds: 2
reference: {spp: 64, batches: 4}
