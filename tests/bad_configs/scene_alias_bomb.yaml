# expect: aliases expand to more than 20000 YAML nodes
experiment: bad
resolution: 16
scenes:
  - scenes/scene-alias-bomb.yaml
renderers: [embree]
samplers: [random]
spp: [1, 2]
seeds: 2
reference: {spp: 64, batches: 4}
