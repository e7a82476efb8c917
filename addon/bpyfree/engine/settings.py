"""What the engine renders with: Scene › Luxmap → core RenderSettings for the viewport and
for F12, and the viewport's refinement stages (fast map frames first). bpy-free."""

from __future__ import annotations

import math

from ....core.backward.render import RenderSettings

PREVIEW_PIXELS = 40_000  # the first viewport frame has at most this many pixels
VIEWPORT_BATCH = 1 << 15  # rays per batch in the viewport: the interrupt latency
VIEWPORT_GROUPS = 4
VIEWPORT_INITIAL_SPP = 8
FINAL_GROUPS = 4
FINAL_INITIAL_SPP = 16


def render_settings(scene, viewport: bool) -> RenderSettings:
    """The engine settings of Scene › Luxmap for the viewport or the final render."""
    s = scene.luxmap
    return RenderSettings(
        variant=s.engine_variant.lower(),
        sampler=s.sampler.lower(),
        seed=int(s.seed),
        groups=VIEWPORT_GROUPS if viewport else FINAL_GROUPS,
        initial_spp=VIEWPORT_INITIAL_SPP if viewport else FINAL_INITIAL_SPP,
        max_spp=int(s.engine_max_spp),
        target_error=float(s.engine_target_error) / 100.0,
        batch=VIEWPORT_BATCH if viewport else RenderSettings.batch,
    )


def viewport_stages(camera, rs: RenderSettings) -> list:
    """(label, camera, settings) of a viewport refinement: fast map frames first."""
    one = dict(
        groups=1,
        initial_spp=1,
        target_error=None,
        sampler=rs.sampler,
        seed=rs.seed,
        batch=rs.batch,
        max_specular_depth=rs.max_specular_depth,
        gather_rays_per_sample=rs.gather_rays_per_sample,
    )
    W, H = camera.width, camera.height
    stages = []
    f = math.ceil(math.sqrt(W * H / PREVIEW_PIXELS))
    if f > 1:
        stages.append(
            (
                "map preview",
                camera.scaled(math.ceil(W / f), math.ceil(H / f)),
                RenderSettings(variant="map", **one),
            )
        )
    stages.append(("map", camera, RenderSettings(variant="map", **one)))
    if rs.variant == "gather":
        stages.append(("gather", camera, RenderSettings(variant="gather", **one)))
    stages.append((f"{rs.variant} adaptive", camera, rs))
    return stages
