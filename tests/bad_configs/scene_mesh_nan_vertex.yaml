# expect: vertex 2 is not finite
experiment: bad
resolution: 16
scenes:
  - scenes/mesh-nan-vertex.yaml
renderers: [embree]
samplers: [random]
spp: [1, 2]
seeds: 2
reference: {spp: 64, batches: 4}
