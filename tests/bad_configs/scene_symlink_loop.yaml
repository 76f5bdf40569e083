# expect: Too many levels of symbolic links
# scenes/loop.yaml is a symlink to itself
experiment: bad
resolution: 16
scenes:
  - scenes/loop.yaml
renderers: [embree]
samplers: [random]
spp: [1, 2]
seeds: 2
reference: {spp: 64, batches: 4}
