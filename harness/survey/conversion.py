"""The conversion check a run applies to each Mitsuba XML scene it uses, once per file.

Before a run renders anything, every XML scene of its config is checked at 16 x 16, 4
spp (:func:`harness.survey.checks.compare_conversion`: Mitsuba tracing the same paths
through our converted scene and through the file itself).  The verdict is cached under
``<cache>/conversion/`` by the sha256 of the file and every file it names, and of the
code that converts and renders it; a relative RMSE above 1e-4 stops the run with one
line naming the file.  A scene the loader or Mitsuba refuses is left to the run's own
refusal (the plan loaded it already; Mitsuba's is the renderer's error).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from harness import SceneError, UserError, store

SIZE = 16
SPP = 4


def _key(path: Path) -> str:
    from .files import content_sha256
    from .runner import code_hash

    blob = json.dumps(
        {"v": store.VERSION, "scene": content_sha256(path), "code": code_hash(), "size": SIZE, "spp": SPP},
        sort_keys=True,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:24]


def measure(path) -> dict:
    """The conversion check of the XML scene ``path`` at :data:`SIZE`, :data:`SPP` (renders)."""
    from harness.renderers import get_renderer
    from harness.scenes import load_scene

    from .checks import CHECK_SAMPLER, compare_conversion, original_renderer

    scene = load_scene(path, resolution=SIZE)
    mxml = get_renderer("mitsuba", scene_source="xml")
    mconv = get_renderer("mitsuba", scene_source="converted")
    orig = original_renderer(mxml, scene).render(scene, CHECK_SAMPLER, {}, SPP, 0)
    conv = mconv.render(scene, CHECK_SAMPLER, {}, SPP, 0)
    return compare_conversion(scene, mxml, conv, orig, SPP)


def check_file(path, cache_dir, where: str | None = None) -> dict | None:
    """Check one XML scene (cached); raises SceneError on a mismatch, None if refused."""
    path = Path(path)
    entry = Path(cache_dir) / "conversion" / f"{_key(path)}.json"
    found = store.read_json(entry)
    if found is None:
        try:
            found = measure(path)
        except UserError:  # refused: the run's own load or render says why, as one line
            return None
        store.write_json_atomic(entry, {"file": str(path), **found}, fsync=False)
    if not found.get("conversion_ok"):
        approx = (
            f"; approximated shapes swapped for the check: {found['approximated']}" if found.get("approximated") else ""
        )
        raise SceneError(
            f"the converted scene does not trace the paths Mitsuba traces through the file "
            f"(conversion check at {SIZE}x{SIZE}, {SPP} spp: relative RMSE "
            f"{found.get('conversion_rel_rmse', float('nan')):.2e} > 1e-4{approx}); "
            "`samplerbench scenes FILE` shows the images",
            file=where or str(path),
        )
    return found


def check_config_scenes(cfg, cache_dir) -> None:
    """:func:`check_file` for every XML scene of a run's config (before anything renders)."""
    from harness.renderers import analytic

    for i, sc in enumerate(cfg.scenes):
        if analytic.is_integrand_scene(sc):
            continue
        path = cfg.scene_path(sc)
        if str(path).lower().endswith(".xml"):
            check_file(path, cache_dir, where=f"{path} (scenes[{i}])")
