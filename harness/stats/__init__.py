"""Statistics of a run: convergence fits and verdicts, multiple testing, the CI check.

- :mod:`harness.stats.convergence`: slope fits over a run's rows (GLM on the squared
  error, seed-bootstrap intervals, the sampler's declared range, the rate verdict).
- :mod:`harness.stats.multitest`: Holm's step-down adjustment, shared by the artifact
  flags, the rate verdicts and the check.
- :mod:`harness.stats.check`: a run's fitted curves against a stored baseline
  (``samplerbench baseline`` / ``samplerbench check``).

Their error rates are measured by the studies in :mod:`harness.studies`.
"""
