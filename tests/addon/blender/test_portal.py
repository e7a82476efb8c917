"""Object › Luxmap › Portal: a mesh marked as a portal is exported as the core scene's
portal (no geometry; kept when hidden from renders), written to scene files as
"portal": true, and used by the bake."""

import numpy as np
import pytest

pytest.importorskip("bpy")
from types import SimpleNamespace  # noqa: E402

import bpy  # noqa: E402

from tests.fixtures.addon_session import Layout, luxmap_module, ms
from tests.fixtures.daylight_rooms import side_lit_room

export = luxmap_module("addon.blender.export")
io = luxmap_module("core.io.scene_file")
tportals = luxmap_module("core.tracing.portals")
tracer = luxmap_module("core.tracing.tracer")
ui = luxmap_module("addon.blender.ui")


def test_portal_object_is_exported_as_a_portal():
    scene = ms.reset()
    V, F, win = side_lit_room()
    ms.mesh_object("Room", V, F, [ms.principled("grey", (0.5,) * 3)])
    pane = ms.mesh_object("Window", win, [(0, 1, 2, 3)])
    pane.luxmap.is_portal = True
    log = []  # Object › Luxmap shows the checkbox and what it does
    ui.LUXMAP_PT_object.draw(SimpleNamespace(layout=Layout(log)), SimpleNamespace(object=pane))
    assert "[is_portal]" in log and any("sampled through this opening" in t for t in log)
    pane.hide_render = True  # a portal need not render
    g, gf = ms.grid((1.5, 1.5, 0.8), (1, 0, 0), (0, 1, 0), 1, 1)
    ms.mesh_object("Meter", g, gf).luxmap.calc_surface = True
    s = scene.luxmap_sky
    s.model, s.cie_type, s.normalisation, s.zenith_luminance_cdm2 = (
        "CIE",
        "OVERCAST",
        "ZENITH",
        5000.0,
    )
    ex = export.export_scene(bpy.context)
    sc = ex.scene
    assert sc.n_input_triangles == len(F)  # the portal is no geometry
    assert sc.portals is not None and sc.portals.names == ["Window"]
    assert sc.portals.total_area == pytest.approx(2.0)
    p = tportals.prepare_portals(sc, tracer.Tracer(sc), "marked")
    assert np.allclose(p.normal, [0, -1, 0])  # oriented towards the sky
    d = io.scene_to_dict(sc)
    assert [m["name"] for m in d["meshes"] if m.get("portal") is True] == ["Window"]
    pane.luxmap.is_portal = False  # unmarked: geometry again
    assert export.export_scene(bpy.context).scene.portals is None
