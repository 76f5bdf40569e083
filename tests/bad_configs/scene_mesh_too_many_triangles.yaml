# expect: over the limit of 8,000,000 triangles
experiment: bad
resolution: 16
scenes:
  - scenes/mesh-too-many-triangles.yaml
renderers: [embree]
samplers: [random]
spp: [1, 2]
seeds: 2
reference: {spp: 64, batches: 4}
