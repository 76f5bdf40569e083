"""Error-rate studies of the statistics, each runnable as ``python -m harness.studies.NAME``.

- ``convergence_sim``: coverage of the slope intervals and the rate verdict's false rate
  on simulated curves that behave like renders.
- ``check_power``: the CI check's false-flag rate and power on injected regressions.
- ``artifact_rates``: false-flag rate and power of the artifact flags on real renders.
- ``verdict_sim``: the rate verdict's error rates on integrands with known answers.

The figures they print are quoted in docs/METHODS.md.
"""
