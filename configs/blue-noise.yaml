# Same MSE, different error you see: blue-noise error distributions against white ones.
# Random, the global Owen-scrambled Sobol', Morton-ordered zsobol (Ahmed & Wonka 2020),
# pmj02bn and Sobol' with blue-noise dithering (Georgiev & Fajardo 2016: one point set
# shifted per pixel by a void-and-cluster mask), on the Cornell box and a glossy scene at
# 128^2.  The headline's second heat map ("error you see") ranks them by the RMSE of the
# error image after a Gaussian blur (metrics.blur_sigma, pixels) instead of the MSE.
#   samplerbench run configs/blue-noise.yaml
experiment: blue-noise
description: Blue-noise samplers and dithering against random and Sobol', MSE vs blurred error, 128x128.
resolution: 128
scenes:
  - cornell-box
  - env-glossy
renderers:
  - embree
samplers:
  - random
  - sobol
  - zsobol
  - pmj02bn
  - padded_sobol
  - {name: sobol, params: {dither: blue_noise}, label: sobol-dithered}
spp: [4, 16, 64]
seeds: 8
reference:
  spp: 4096
  batches: 8
