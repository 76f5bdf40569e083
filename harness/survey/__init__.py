"""Which of a user's Mitsuba XML scenes work, and how well (``samplerbench scenes``).

One row per XML scene file (:mod:`harness.survey.files` tells scenes from the files
they only ``<include>``):

* rendered on each renderer, or refused with the loader's one line and the plugin;
* the *conversion check* (:mod:`harness.survey.checks`): Mitsuba rendering our
  converted scene against Mitsuba rendering the original file, with the same shared
  sampler and seed, so the same paths: their relative RMSE is float rounding when the
  conversion is exact.  Shapes the tracer approximates (analytic spheres and disks
  become triangle meshes, vertex normals are dropped) are named, and the conversion is
  then also checked with Mitsuba rendering the original file's own objects with the
  approximated shapes swapped for the converted meshes, which separates the
  conversion from the approximation;
* embree against Mitsuba on the original file: two independent references
  (batch means), channel means and the share of pixels with ``|z| < 4``
  (:func:`harness.metrics.agreement.reference_agreement`);
* where the scene's folder holds Mitsuba's committed references
  (``refs/<name>_ref_rgb.exr`` and ``_var.exr``), the statistic of Mitsuba's own render
  tests (:mod:`harness.survey.rendertest`).

:mod:`harness.survey.runner` runs the scenes in worker processes with a per-scene
timeout, caches each row by the sha256 of the scene file and the files it names, and
writes ``scenes.csv`` and the page (:mod:`harness.survey.page`).
:mod:`harness.survey.conversion` is the small check a run applies the first time it
uses an XML scene.
"""
