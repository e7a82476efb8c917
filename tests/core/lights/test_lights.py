"""The light interface (core/lights/): an abstract base with flags, implemented by
every light including a mirror's image source; scene files parsed in io/scene_file.py."""

import ast
import os

import numpy as np
import pytest

from luxmap.core import (
    CosineLight,
    Light,
    Material,
    PointLight,
    Scene,
    SceneError,
    SpotLight,
    SunLight,
    TabulatedLight,
)
from luxmap.core.io.scene_file import light_from_dict
from luxmap.core.lights.base import PositionalLight
from luxmap.core.lights.mirror_images import VirtualLight, image_sources
from tests.fixtures import ROOT

CORE = os.path.join(ROOT, "core")


def test_light_is_abstract_and_a_light_without_intensity_cannot_be_made():
    with pytest.raises(TypeError):
        Light()

    class NoIntensity(PositionalLight):
        position = np.zeros(3)
        flux_lm = 0.0

        def to_dict(self):
            return {}

    with pytest.raises(TypeError):
        NoIntensity()


def test_flags_say_what_each_light_is():
    p = PointLight([0, 0, 1], 10.0)
    s = SpotLight([0, 0, 1], [0, 0, -1], 10.0)
    t = TabulatedLight([0, 0, 1], [0, 90, 180], [0], [1.0, 1.0, 1.0])
    c = CosineLight([0, 0, 1], [0, 0, -1], 1.0)
    sun = SunLight([0, 0, -1], 1000.0)
    for light in (p, s, t, c):
        assert light.at_position and not light.parallel and not light.is_image
    assert p.isotropic and not (s.isotropic or t.isotropic or c.isotropic or sun.isotropic)
    assert sun.parallel and not sun.at_position
    # toward() is a named pair for every light
    pts = np.array([[1.0, 0, 0], [0, 2.0, 0]])
    for light in (p, s, t, c, sun):
        tw = light.toward(pts)
        assert tw.direction.shape == (2, 3) and tw.distance_m.shape == (2,)
        np.testing.assert_allclose(np.linalg.norm(tw.direction, axis=1), 1.0)


def _mirror_scene(light):
    # a mirror (specular 0.8) in the plane x = 1 and a diffuse floor far below
    V = np.array(
        [
            [1, -1, -1],
            [1, 1, -1],
            [1, 1, 1],
            [1, -1, 1],
            [-9, -9, -5],
            [9, -9, -5],
            [9, 9, -5],
            [-9, 9, -5],
        ],
        float,
    )
    F = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    return Scene(
        V, F, [0, 0, 1, 1], [Material("mirror", specular=0.8), Material("floor", 0.5)], [light]
    )


def test_a_mirror_image_is_a_light_with_the_reflected_intensity():
    spot = SpotLight([0.2, 0.1, 0.3], [1.0, 0.3, -0.2], 500.0, cone_angle_deg=70.0, blend=0.4)
    sc = _mirror_scene(spot)
    images, covered = image_sources(sc)[:2]
    assert len(images) == 1 and covered[0].sum() == 2
    img = images[0]
    assert isinstance(img, VirtualLight) and isinstance(img, Light)
    assert img.is_image and img.at_position and img.flux_lm == 0.0
    np.testing.assert_allclose(img.position, [1.8, 0.1, 0.3], atol=1e-15)
    # independent reference: points x on the light's side; the path image → x crosses the
    # mirror at m (line-plane intersection); the real light's intensity toward m, times ρs
    rng = np.random.default_rng(3)
    x = np.c_[rng.uniform(-2, 0.9, 50), rng.uniform(-0.8, 0.8, 50), rng.uniform(-0.8, 0.8, 50)]
    t = (1.0 - img.position[0]) / (x[:, 0] - img.position[0])
    m = img.position + t[:, None] * (x - img.position)
    to_m = (m - spot.position) / np.linalg.norm(m - spot.position, axis=1)[:, None]
    ref = 0.8 * spot.intensity(to_m)
    leave = (x - img.position) / np.linalg.norm(x - img.position, axis=1)[:, None]
    np.testing.assert_allclose(img.intensity(leave), ref, rtol=1e-12, atol=1e-9)
    assert ref.max() > 100 and (ref == 0).any()  # inside and outside the cone both tested
    # it reaches the mirror's front side only
    to_img = img.position[None, :] - np.array([[0.5, 0, 0], [1.5, 0, 0]])
    assert img.may_reach(to_img, np.einsum("ij,ij->i", to_img, to_img)).tolist() == [True, False]


def test_a_sun_and_an_image_have_no_image():
    sc = _mirror_scene(SunLight([1, 0, -1], 1000.0))
    assert image_sources(sc)[0] == []


def test_a_scene_names_a_light_that_is_not_a_light():
    with pytest.raises(SceneError, match="lights must be Light objects"):
        Scene(np.eye(3), [[0, 1, 2]], 0, [Material("m", 0.5)], [{"type": "point"}])


@pytest.mark.parametrize(
    "light",
    [
        PointLight([0, 0, 1], 10.0, name="p"),
        SpotLight([0, 0, 1], [0, 1, -1], 10.0, 60.0, 0.3, name="s"),
        TabulatedLight([0, 0, 1], [0, 90, 180], [0, 180, 360], np.ones((3, 3)), name="t"),
        CosineLight([0, 0, 1], [0, 0, -1], 3.0, name="c"),
        SunLight([0, 0.5, -1], 800.0, name="sun"),
    ],
)
def test_scene_file_dictionaries_round_trip(light):
    d = light.to_dict()
    back = light_from_dict(d)
    assert type(back) is type(light) and back.to_dict().keys() == d.keys()
    for key, value in d.items():  # unit vectors are renormalised: equal to rounding
        if isinstance(value, str):
            assert back.to_dict()[key] == value
        else:
            np.testing.assert_allclose(back.to_dict()[key], value, rtol=0, atol=1e-15)


def test_no_core_module_branches_on_a_light_kind_string():
    """Lights are asked by their flags: `x.kind == "sun"` and the like are not allowed."""
    bad = []
    for dirpath, _, files in os.walk(CORE):
        for f in files:
            if not f.endswith(".py"):
                continue
            path = os.path.join(dirpath, f)
            for node in ast.walk(ast.parse(open(path, encoding="utf-8").read())):
                if not isinstance(node, ast.Compare):
                    continue
                sides = [node.left] + list(node.comparators)
                kind = any(isinstance(x, ast.Attribute) and x.attr == "kind" for x in sides)
                text = any(
                    isinstance(x, ast.Constant) and isinstance(x.value, str) for x in sides
                ) or any(
                    isinstance(x, (ast.Tuple, ast.List, ast.Set))
                    and any(
                        isinstance(e, ast.Constant) and isinstance(e.value, str) for e in x.elts
                    )
                    for x in sides
                )
                if kind and text:
                    bad.append(f"{os.path.relpath(path, CORE)}:{node.lineno}")
    assert not bad, f"branches on light.kind strings (use the Light flags): {bad}"
