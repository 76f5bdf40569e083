# expect: Too many levels of symbolic links
# the scene's mesh file meshes/loop.obj is a symlink to itself
experiment: bad
resolution: 16
scenes:
  - scenes/mesh-symlink-loop.yaml
renderers: [embree]
samplers: [random]
spp: [1, 2]
seeds: 2
reference: {spp: 64, batches: 4}
