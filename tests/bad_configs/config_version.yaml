# expect: unsupported config version 7
version: 7
experiment: bad
resolution: 16
scenes: [cornell-box]
renderers: [embree]
samplers: [random]
spp: [1, 2, 4]
