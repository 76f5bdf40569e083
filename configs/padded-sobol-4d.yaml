# Padded against global Sobol' on the 4D integrands with known answers: the padded
# sampler makes every dimension pair its own (0,2)-net (pbrt-v4's PaddedSobolSampler), the
# global one draws dims 0-3 from one 4D Sobol' net.  4x4 pixels x 16 seeds per level.
#   samplerbench run configs/padded-sobol-4d.yaml
experiment: padded-sobol-4d
description: padded_sobol vs sobol (and pmj02, random) on the 4D analytic integrands, N = 4..4096.
resolution: 4
scenes:
  - product-4d
  - genz-oscillatory-4d
renderers:
  - analytic
samplers:
  - random
  - sobol
  - padded_sobol
  - pmj02
spp: {min: 4, max: 4096, factor: 4}
seeds: 16
reference:
  spp: 2
  batches: 2
