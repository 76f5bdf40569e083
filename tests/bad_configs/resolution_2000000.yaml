# expect: of memory
# the reported case: every job used to fail with "MemoryError: Unable to allocate 87.3 TiB"
experiment: bad
resolution: 2000000
scenes: [cornell-box]
renderers: [embree]
samplers: [random]
spp: [1, 2]
seeds: 2
reference: {spp: 64, batches: 4}
