# expect: not a text OBJ file
experiment: bad
resolution: 16
scenes:
  - scenes/mesh-not-a-mesh.yaml
renderers: [embree]
samplers: [random]
spp: [1, 2]
seeds: 2
reference: {spp: 64, batches: 4}
