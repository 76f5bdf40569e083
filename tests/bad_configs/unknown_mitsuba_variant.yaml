# expect: renderers[1]
experiment: bad
resolution: 16
scenes: [cornell-box]
renderers:
  - embree
  - {name: mitsuba, variant: llvm_spectral_nonsense}
samplers: [random]
spp: [1, 2, 4]
seeds: 2
reference: {spp: 64, batches: 4}
