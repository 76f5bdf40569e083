"""Scene spec shared by both renderers: YAML scene files and built-in scenes.

>>> from harness.scenes import load_scene, builtin_names
>>> scene = load_scene("cornell-box", resolution=64)

See :mod:`harness.scenes.loader` for the YAML format and
:mod:`harness.scenes.spec` for the records and the conventions both renderers share.
"""

from .loader import builtin_names, load_scene, parse_scene
from .spec import (
    Bitmap,
    Camera,
    Checkerboard,
    Conductor,
    ConstantEnvironment,
    Dielectric,
    Diffuse,
    DirectionalLight,
    EnvironmentMap,
    Integrator,
    Plastic,
    PointLight,
    RoughConductor,
    RoughDielectric,
    RoughPlastic,
    Scene,
    Shape,
    SpotLight,
    ThinDielectric,
)

__all__ = [
    "Bitmap",
    "Camera",
    "Checkerboard",
    "Conductor",
    "ConstantEnvironment",
    "Dielectric",
    "Diffuse",
    "EnvironmentMap",
    "Integrator",
    "Plastic",
    "PointLight",
    "RoughConductor",
    "RoughDielectric",
    "RoughPlastic",
    "Scene",
    "Shape",
    "ThinDielectric",
    "SpotLight",
    "DirectionalLight",
    "builtin_names",
    "load_scene",
    "parse_scene",
]
