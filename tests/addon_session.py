"""Shared set-up of the add-on tests (import after `pytest.importorskip("bpy")`): the
sample-scene builders (sample_blends/make_samples.py) and Luxmap registered from this
checkout, once, in the pytest process's one bpy session."""

import importlib
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "sample_blends"))
import bpy  # noqa: E402
import make_samples as ms  # noqa: E402

lux = ms.ensure_luxmap()


def open_plane_with_meter():
    """A fresh file: a 10 m grey ground (ρ 0.5, the only geometry: open to the sky) with a
    1 m calculation surface "Meter" on it. Returns the scene."""
    scene = ms.reset()
    v, f = ms.grid((-5, -5, 0), (10, 0, 0), (0, 10, 0), 2, 2)
    ms.mesh_object("Ground", v, f, [ms.principled("grey", (0.5,) * 3)])
    g, gf = ms.grid((-0.5, -0.5, 0.0), (1, 0, 0), (0, 1, 0), 1, 1)
    ms.mesh_object("Meter", g, gf).luxmap.calc_surface = True
    return scene


def luxmap_module(name: str):
    """A module of the registered Luxmap package, e.g. "addon.blender.export" or "core.render"."""
    return importlib.import_module(f"{lux.__name__}.{name}")


class Layout:
    """A stand-in for a panel's UILayout (background mode has none): records what draw()
    shows and checks that every property it shows exists and every operator is registered."""

    def __init__(self, log):
        self.log = log
        self.active = self.alert = self.enabled = True

    def _child(self, *args, **kwargs):
        return Layout(self.log)

    row = column = box = split = grid_flow = column_flow = _child

    def prop(self, data, name, **kwargs):
        assert name in data.bl_rna.properties, f"{type(data).__name__} has no property {name!r}"
        self.log.append(f"[{name}]")

    def label(self, text="", **kwargs):
        self.log.append(text)

    def operator(self, idname, **kwargs):
        mod, name = idname.split(".")
        assert hasattr(bpy.types, f"{mod.upper()}_OT_{name}"), f"operator {idname} not registered"
        self.log.append(f"<{idname}>")

    def progress(self, factor=0.0, type="BAR", text=""):
        self.log.append(f"progress {factor:.2f} {text}")

    def separator(self, **kwargs):
        pass
