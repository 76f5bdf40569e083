"""Running an experiment: jobs, the job graph, references, executors, the driver.

* :mod:`harness.run.jobs` -- the frozen job dataclasses and the worker's ``execute``;
* :mod:`harness.run.plan` -- config -> :class:`~harness.run.plan.Plan` (references and
  renders, what already verifies);
* :mod:`harness.run.references` -- combining reference batches, the agreement table;
* :mod:`harness.run.executors` -- the ``Executor`` protocol (inline, local pool, Dask)
  and ``make_executor``;
* :mod:`harness.run.prepare` -- config + overrides -> run folder, plan and resource
  checks (everything checked before anything is written);
* :mod:`harness.run.driver` -- ``execute_plan``: batches, then renders as their
  references become ready (the references' states: ``Ref``); ``run_experiment``: the
  run folder's steps (clean, jobs, assemble, report) around it.
"""
