"""Luxmap's Blender adapter: a thin layer between bpy and the NumPy core (`../core`), in
two folders, imports flowing one way (bpyfree < blender < cli, this file;
tests/test_layout.py checks it):

    bpyfree/      what needs no Blender: imports and is tested without bpy
        convert.py    the unit conventions (683 lm/W, Rec. 709 luminance), pure functions
        errors.py     ExportError, the one error for the user
        faceids.py    the face ids that lead results back to the original faces
        sidecar.py    the engine's bake saved beside the .blend: format, reading, restore
        engine/       the render engine's bpy-free parts: bake cache, cameras, render
                      settings, display, the viewport session, the F12 passes
    blender/      what reads or writes Blender data (bpy imported here only)
        export.py     evaluated depsgraph → core.Scene (+ maps back to the original faces)
        materials.py  shader nodes → reflectance parts;  lights.py  lights → cd / lm
        sky.py        Scene › Luxmap › Sky and the World → the core sky
        bake.py       export → simulate → write back, shared by operator, CLI and tests
        writeback.py  results → FACE attributes, false colour, statistics, report
        persist.py    the save / load handlers around bpyfree/sidecar.py
        properties.py / operators.py / ui.py   what Blender shows
        engine/       the LUXMAP render engine: the RenderEngine, F12, the viewport, drawing
    cli.py        `blender -b f.blend -c luxmap bake …` and `python -m luxmap.addon.cli f.blend bake …`

Nothing is imported at module level: the package imports without Blender (the core tests,
the CLI parser), and `register()` pulls in the bpy parts (blender/__init__.py registers them
and the CLI's command).
"""


def register():
    from . import blender, cli

    blender.register(command=(cli.PROG, cli.execute))


def unregister():
    from . import blender

    blender.unregister()
