"""The render engine's light scenes without Blender (addon/bpyfree/light_scenes.py): a
light scene's image is the dimmed sum of the groups' (errors in quadrature, the fewest
samples of the groups that are on), the kept images are bounded in count and bytes, and a
view's key changes with the camera."""

import numpy as np

from luxmap.addon.bpyfree import light_scenes as kept
from luxmap.core.backward.camera import Camera, look_at
from luxmap.core.backward.render import RenderResult, RenderSettings


def image(L, se, spp, E, shape=(2, 3)):
    f = np.full(shape, 1.0)
    return RenderResult(
        L * f, se * f, spp * f, E * f, np.ones(shape, bool), {"rounds": 1, "seconds": 0.5}
    )


def test_a_light_scenes_image_is_the_dimmed_sum():
    a, b = image(10.0, 1.0, 16, 100.0), image(4.0, 2.0, 64, 40.0)
    b.illuminance_lx[0, 0] = np.nan  # sees no diffuse surface in b's samples
    b.converged[1, 2] = False
    out = kept.combine_images({"a": a, "b": b}, {"a": 0.5, "b": 1.0}, "evening")
    np.testing.assert_allclose(out.luminance_cdm2, 0.5 * 10 + 4)
    np.testing.assert_allclose(out.stderr_cdm2, np.hypot(0.5 * 1.0, 2.0))
    assert np.isnan(out.illuminance_lx[0, 0]) and out.illuminance_lx[1, 1] == 90.0
    assert (out.spp == 16).all() and not out.converged[1, 2] and out.converged.sum() == 5
    assert out.stats["light_scene"] == "evening" and out.stats["converged_fraction"] == 5 / 6
    off = kept.combine_images({"a": a, "b": b}, {"a": 1.0}, "a alone")
    np.testing.assert_allclose(off.luminance_cdm2, 10.0)
    assert (off.spp == 16).all() and off.converged.all()  # b is off: its samples do not count


def test_the_kept_images_are_bounded_and_keyed_by_the_view():
    one = image(1.0, 0.1, 4, 1.0, shape=(100, 100))
    size = kept.image_bytes(one)
    cache = kept.ImageCache(size=8, max_bytes=int(2.5 * size))
    for k in range(4):
        cache.put(("bake", k), one)
    assert len(cache) == 2 and cache.get(("bake", 0)) is None and cache.get(("bake", 3)) is one
    rs = RenderSettings()
    cam = Camera(32, 18, matrix_world=look_at([0, 0, 1], [1, 0, 1]))
    moved = Camera(32, 18, matrix_world=look_at([0, 0.01, 1], [1, 0, 1]))
    assert kept.view_key(cam, rs) == kept.view_key(
        Camera(32, 18, matrix_world=cam.matrix_world), rs
    )
    assert kept.view_key(cam, rs) != kept.view_key(moved, rs)
    assert kept.view_key(cam, rs) != kept.view_key(cam, RenderSettings(max_spp=64))


def test_the_engine_bakes_a_group_with_its_seed_and_a_share_of_the_time_box():
    from luxmap.core import Settings
    from luxmap.core.bake.light_scenes import group_seed

    st = kept.engine_settings(Settings(seed=7, time_limit_s=6.0), "desk", 3)
    assert st.time_limit_s == 2.0 and st.seed == group_seed(7, "desk") != 7
    assert kept.engine_settings(Settings(seed=7), "desk", 3).time_limit_s is None
