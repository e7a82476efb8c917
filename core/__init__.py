"""Luxmap core: QMC photon tracing into a per-triangle illumination map.

A plain NumPy + embreex library (no bpy): scene data in, arrays out. Every module imports
its siblings relatively so the package runs both in a venv and inside the Blender extension.
Units: metres, candela (cd), lumen (lm), lux (lx), cd/m².

Subpackages, lowest layer first (a module imports only its own subpackage or lower ones;
tests/test_layout.py enforces it):

    version     __version__ alone (any layer may name it)
    sampling/   QMC sequences, warps, frames, quadrature rules, estimates (mean ± error)
    resources/  the memory a run needs (estimated before it starts), the progress interface
    output/     EXR / PNG writers, false colour and legends
    scene/      the scene description: geometry, materials and optics, light sources,
                photometric files, sky / environment, mirror image sources, scene files
    tracing/    Embree ray queries (the only embreex user) and analytic direct light
    forward/    the forward pass: the adaptive illumination map and QMC photon tracing
    backward/   the backward pass: sensor gathers, cameras, images
    simulation  one bake: randomisations, stopping rule, split runs
    design/     EN 12464-1 calculation areas and activities, UGR, the design report;
                __main__ the CLI
"""

from .backward.camera import Camera, look_at
from .backward.render import Renderer, RenderResult, RenderSettings
from .bake import Cancelled, Result, Settings, Simulation, load_parts, save_part, simulate
from .io.scene_file import load_scene, save_scene, scene_from_dict
from .lights.area import AreaLight
from .lights.base import Light
from .lights.cosine import CosineLight, area_light
from .lights.point import PointLight
from .lights.spot import SpotLight
from .lights.sun import SunLight
from .lights.tabulated import TabulatedLight
from .scene.model import Material, Scene, SceneError, SceneWarning
from .sky.environment import EnvironmentMap
from .version import __version__

__all__ = [
    "__version__",
    "Scene",
    "Material",
    "SceneError",
    "SceneWarning",
    "Light",
    "PointLight",
    "SpotLight",
    "TabulatedLight",
    "CosineLight",
    "SunLight",
    "AreaLight",
    "area_light",
    "EnvironmentMap",
    "load_scene",
    "save_scene",
    "scene_from_dict",
    "Settings",
    "Simulation",
    "Result",
    "simulate",
    "Cancelled",
    "save_part",
    "load_parts",
    "Camera",
    "look_at",
    "Renderer",
    "RenderSettings",
    "RenderResult",
]
