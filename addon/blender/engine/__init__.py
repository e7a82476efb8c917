"""Luxmap as a Blender render engine (`LUXMAP`): photometric images from the baked map.

One module per seam; the bpy-free ones (bake cache, cameras, render settings, display,
viewport session, F12 passes) are in addon/bpyfree/engine/, imported and tested without
Blender. Here, the Blender side:

    sync.py           the evaluated depsgraph → the scene to bake (export.build_core_scene)
    viewport.py       view_update / view_draw: what the engine does on the main thread
    draw.py           the image and the overlay (status, legend): gpu + blf, imported
                      where they are used
    final.py          the F12 render: export, bake, rounds into the render result
    render_engine.py  the RenderEngine class, its registration and property tags

Viewport (Rendered shading)
    `view_update` (main thread) exports the evaluated depsgraph with export.py's collector
    and fingerprints the core scene together with the bake settings. Same fingerprint (a
    camera moved, a display setting changed, an unrelated datablock was touched): nothing
    to do. New fingerprint (geometry, lights, materials, bake settings): the bake is stale;
    the last image stays on screen with "bake stale" in the overlay while the worker
    re-bakes. `view_draw` (main thread) turns the region's view and window matrices into a
    `ViewCamera`; a changed view restarts ONLY the backward pass (the map is camera-
    independent, docs/method.md §4). It then uploads the latest buffer (when it changed) and draws
    it with `draw_texture_2d` between `bind_display_space_shader`/`unbind…`, draws the
    overlay (status, legend with units) with gpu + blf, and calls `tag_redraw` while the
    worker still refines.
    The worker thread touches NumPy and the core only, never bpy: bake (cancelled by a newer
    scene), then the backward pass in stages: a `map` frame at ≤ 40 000 pixels, a full-
    resolution `map` frame, a 1-sample `gather` frame, then the adaptive loop
    (`Renderer.progressive`, 4 groups) until every pixel is under the target error or hits
    the sample cap. A change or `free` interrupts it within one ray batch (2^15 rays).

F12 (`render()`, also in --background)
    Exports the render depsgraph, bakes when the in-memory bake cache holds no bake of this
    exact scene and these bake settings, renders the scene camera with the engine settings
    (adaptive, 4 groups) and writes after every round (headless: once, at the end):
    Combined (what the display mode shows, scene-linear), Luminance.Y (cd/m²),
    Illuminance.E (lx on the first diffuse surface; 0 where the pixel sees none), Error.Y
    (standard error of the luminance, cd/m², from the groups pooled over similar
    neighbours: the backward pass only, the map's own noise is not in it) and Samples.N
    (samples per pixel). With `image_settings.media_type = 'MULTI_LAYER_IMAGE'`
    Blender saves all of them to one multilayer EXR.

Bakes: the engine bakes by itself, with the scene's Luxmap bake settings, and keeps the
last two bakes in memory for the session (`cache.CACHE`), shared by the viewport and F12.
Saving the .blend saves the last bake beside it (addon/bpyfree/sidecar.py: `<file>.blend.luxmap.npz`,
named by the scene); after reopening, the cache's `restore` hook takes it instead of
baking while the scene fingerprint is unchanged, and reports it stale otherwise.
Calculation surfaces are not geometry and their sensors are not gathered by the engine's
bake.

Units and conventions: positions in metres (scene unit scale); rays leaving the scene see
0 cd/m² unless Sky from World is on; false colours are sRGB colours stored scene-linear,
so they show exactly with the Standard view transform (AgX/Filmic reshape them).

Nothing here imports bpy at package level: `register()` pulls in the Blender parts.
"""


def register():
    from . import render_engine

    render_engine.register()


def unregister():
    from . import render_engine

    render_engine.unregister()
