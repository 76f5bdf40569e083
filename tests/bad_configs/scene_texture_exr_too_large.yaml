# expect: is too large (100000 x 100000 texels)
# never decoded: the header's size is over the texel limit
experiment: bad
resolution: 16
scenes:
  - scenes/texture-exr-too-large.yaml
renderers: [embree]
samplers: [random]
spp: [1, 2]
seeds: 2
reference: {spp: 64, batches: 4}
