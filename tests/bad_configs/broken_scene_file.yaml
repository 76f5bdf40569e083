# expect: broken-scene.yaml
experiment: bad
resolution: 16
scenes:
  - scenes/broken-scene.yaml
renderers: [embree]
samplers: [random]
spp: [1, 2, 4]
seeds: 2
reference: {spp: 64, batches: 4}
