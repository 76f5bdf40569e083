# Integrands with known answers: every shared sampler on every built-in
# integrand of the analytic renderer, N = 4..4096 points per pixel, 16 seeds.
#   samplerbench run configs/integrands.yaml
# Each pixel is an independent estimate of the integral; 4x4 pixels x 16 seeds = 256
# replicates per level estimate each MSE (relative s.e. ~9 % for Gaussian errors); the
# target is <= 2 minutes on 2 cores (timed on a quiet machine with
# `time samplerbench run configs/integrands.yaml`).  The report's "Integrands with known
# answers" section shows the Koksma-Hlawka bound (koksma_hlawka.csv) and the rates beside
# theory; the rate verdicts' measured error rates are in docs/METHODS.md, section 6.
experiment: integrands
description: Known integrals on [0,1]^d; every shared sampler; Koksma-Hlawka bound where the variation is finite.
resolution: 4
scenes:
  - gaussian-2d
  - product-4d
  - disk-2d
  - halfplane-2d
  - genz-oscillatory-4d
renderers:
  - analytic
samplers:
  - random
  - fixed
  - stratified
  - {name: halton, params: {randomization: owen}}
  - halton_fixed
  - sobol
  - pmj02
  - zsobol
  - lattice
spp: {min: 4, max: 4096, factor: 4}
seeds: 16
# the analytic reference is exact (zero variance); two batches of the 'exact' sampler
reference:
  spp: 2
  batches: 2
