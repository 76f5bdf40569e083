"""What the report reads of a run folder: :class:`harness.store.RunFolder`.

The report reads only files: ``results.csv`` (one row per render), ``convergence.csv``
(one row per curve), ``config.yaml``, ``machine.json``, the renders under
``renders/<scene>/<renderer>/<sampler label>/spp<N>-seed<S>.exr`` and the references
under ``references/<scene>/<renderer>.exr`` (+ ``.var.exr``).  Nothing is re-rendered.
The run-folder API itself lives in :mod:`harness.store` (``RunFolder``) and
:mod:`harness.assemble` (``load_run``); the names below are the report's spellings.
"""

from __future__ import annotations

from harness.assemble import ensure_csvs, load_run  # noqa: F401
from harness.store import RunFolder, RunFolderError  # noqa: F401
from harness.values import sampler_params as parse_params  # noqa: F401

#: The report's name for a loaded run folder.
Run = RunFolder

# Order in which error metrics are preferred when one curve metric is shown.
METRIC_PREFERENCE = ("mse_corrected", "mse", "relmse", "rmse")
