"""Standard skies (sky.py): closed forms, independent quadrature, sampling, photons, keys."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy import integrate
from scipy.stats import qmc

from luxmap.core import Material, Scene, Settings, simulate
from luxmap.core.io.scene_file import scene_from_dict
from luxmap.core.scene.model import SceneError
from luxmap.core.sky.solar import direction_from_angles
from luxmap.core.sky.standard import CIE_GENERAL_SKIES, cie_sky, kittler_direct_normal_lx, perez_sky

SUN = direction_from_angles(35.0, 160.0)


def sun_centred_integral(sky, weight_cos=True):
    """∫ L/L_z (cos Z)^k dω over the upper hemisphere in coordinates centred on the sun
    (χ, ψ), where the indicatrix depends on χ only, so the cusp at the sun is no
    singularity; for each χ the part above the horizon is |ψ| < ψ_max(χ) in closed form.
    Outer adaptive quadrature (scipy), inner 256-point Gauss–Legendre: independent of the
    panels sky.py integrates with."""
    zs = math.radians(90.0 - sky.sun_altitude_deg)
    cs, ss = math.cos(zs), math.sin(zs)
    x, w = np.polynomial.legendre.leggauss(256)
    t1 = np.array([1.0, 0, 0])
    # a frame with the sun as pole: e1 in the sun's vertical plane pointing to the zenith
    s = sky.sun_direction
    e1 = np.array([0, 0, 1.0]) - s[2] * s
    e1 = e1 / np.linalg.norm(e1) if np.linalg.norm(e1) > 1e-12 else t1
    e2 = np.cross(s, e1)

    def inner(chi):
        c, sn = math.cos(chi), math.sin(chi)
        # cos Z = c cs + sn ss cos ψ > 0
        if sn * ss < 1e-15:
            pmax = math.pi if c * cs > 0 else 0.0
        else:
            pmax = math.acos(min(1.0, max(-1.0, -c * cs / (sn * ss))))
        if pmax <= 0:
            return 0.0
        psi = 0.5 * pmax * (x + 1)
        d = (
            c * s[None, :]
            + sn * np.cos(psi)[:, None] * e1[None, :]
            + sn * np.sin(psi)[:, None] * e2[None, :]
        )
        d[:, 2] = np.maximum(d[:, 2], 1e-300)
        f = sky.relative_luminance(d) * (d[:, 2] if weight_cos else 1.0)
        return 2.0 * 0.5 * pmax * float(np.dot(w, f)) * sn

    pts = sorted({abs(math.pi / 2 - zs), min(math.pi, math.pi / 2 + zs), 0.3})
    val, _ = integrate.quad(inner, 0.0, math.pi, points=pts, epsabs=0, epsrel=1e-11, limit=400)
    return val


def test_moon_spencer_and_uniform_closed_forms():
    sky = cie_sky("overcast", SUN, zenith_luminance_cdm2=1000.0, ground="none")
    assert abs(sky.diffuse_horizontal_lx / (7 / 9 * math.pi * 1000.0) - 1) < 1e-13
    # L(Z) = Lz (1 + 2 cos Z)/3: horizon at a third of the zenith, no azimuth dependence
    d = np.array([[0, 0, 1.0], [1, 0, 1e-15], [0, -math.sqrt(0.5), math.sqrt(0.5)]])
    np.testing.assert_allclose(
        sky.radiance(d), [1000, 1000 / 3, 1000 * (1 + math.sqrt(2)) / 3], rtol=1e-14
    )
    uni = cie_sky(5, SUN, diffuse_horizontal_lx=math.pi * 250.0, ground="none")
    np.testing.assert_allclose(
        uni.radiance(np.array([[0.6, 0, 0.8], [0, 1, 1e-9]])), 250.0, rtol=1e-12
    )
    assert abs(uni.integral / (2 * math.pi * 250.0) - 1) < 1e-13  # ∫ L dω: the upper half


def test_type_1_against_a_one_dimensional_integral():
    a, b = CIE_GENERAL_SKIES[1][:2]
    ref, _ = integrate.quad(
        lambda z: (
            (1 + a * math.exp(b / math.cos(z)))
            / (1 + a * math.exp(b))
            * math.cos(z)
            * math.sin(z)
            * 2
            * math.pi
        ),
        0,
        math.pi / 2,
        epsrel=1e-13,
    )
    sky = cie_sky(1, SUN, zenith_luminance_cdm2=1.0)
    assert abs(sky.diffuse_horizontal_lx / ref - 1) < 1e-12
    # ISO 15469 type 1 is within 3 % of Moon–Spencer's E_h/L_z = 7π/9 (it approximates it)
    assert abs(ref / (7 * math.pi / 9) - 1) < 0.03


@pytest.mark.parametrize("sky_type", list(range(1, 16)))
def test_each_type_integrates_to_its_normalisation(sky_type):
    sun = direction_from_angles(25.0 + 3 * sky_type, 10.0 * sky_type)
    sky = cie_sky(sky_type, sun, diffuse_horizontal_lx=20000.0, ground="none")
    got = sky.zenith_luminance_cdm2 * sun_centred_integral(sky)
    assert abs(got / 20000.0 - 1) < 1e-8
    flux = sky.zenith_luminance_cdm2 * sun_centred_integral(sky, weight_cos=False)
    assert abs(flux / sky.integral - 1) < 1e-8
    # the definition: L/Lz = 1 at the zenith; f and φ as ISO 15469 writes them
    assert abs(sky.radiance(np.array([[0, 0, 1.0]]))[0] / sky.zenith_luminance_cdm2 - 1) < 1e-14
    a, b, c, d, e, _ = CIE_GENERAL_SKIES[sky_type]
    w = np.array([[0.3, -0.4, math.sqrt(0.75)]])
    chi = math.acos(float(w[0] @ sky.sun_direction))
    zs = math.radians(90 - sky.sun_altitude_deg)
    ref = (
        (1 + c * (math.exp(d * chi) - math.exp(d * math.pi / 2)) + e * math.cos(chi) ** 2)
        * (1 + a * math.exp(b / w[0, 2]))
        / (
            (1 + c * (math.exp(d * zs) - math.exp(d * math.pi / 2)) + e * math.cos(zs) ** 2)
            * (1 + a * math.exp(b))
        )
    )
    assert abs(sky.relative_luminance(w)[0] / ref - 1) < 1e-13


def test_radiance_is_analytic_no_steps_at_horizon_or_sun():
    sky = cie_sky("clear", SUN, zenith_luminance_cdm2=5000.0, ground="none")
    # along a great circle through the sun: neighbouring directions 1e-7 rad apart differ by
    # the slope alone (a texel map would jump by whole texel steps)
    t = np.linspace(-0.3, 0.3, 60001)
    s = sky.sun_direction
    p = np.cross(s, [0, 0, 1.0])
    p /= np.linalg.norm(p)
    d = np.cos(t)[:, None] * s + np.sin(t)[:, None] * p
    L = sky.radiance(d)
    assert np.max(np.abs(np.diff(L))) / L.max() < 2e-4
    # the horizon: L → Lz φ(90°)f(χ)/… continuously from above (the ground is black)
    h = np.array([[math.cos(e), 0.0, math.sin(e)] for e in (1e-9, 1e-6, 1e-3)])
    L = sky.radiance(h)
    assert abs(L[0] / L[1] - 1) < 1e-5 and abs(L[1] / L[2] - 1) < 2e-3


@pytest.mark.parametrize("kind", ["overcast", "clear", 15, "disc"])
def test_sampling_is_unbiased_and_pdf_consistent(kind):
    kw = dict(direct_normal_lx=70000.0, sun_as="disc") if kind == "disc" else {}
    sky = cie_sky(
        "clear" if kind == "disc" else kind,
        SUN,
        diffuse_horizontal_lx=12000.0,
        ground_reflectance=0.3,
        **kw,
    )
    R, N = 16, 1 << 13
    est_h, est_f = [], []
    for r in range(R):
        u = qmc.Sobol(2, seed=100 + r).random(N)
        d, p = sky.sample(u)
        np.testing.assert_allclose(p, sky.pdf(d), rtol=1e-12)
        f = sky.radiance(d) / p
        est_h.append(np.mean(f * np.maximum(d[:, 2], 0)))
        est_f.append(np.mean(f))
    for est, ref in ((est_h, sky.global_horizontal_lx), (est_f, sky.integral)):
        m, se = np.mean(est), np.std(est, ddof=1) / math.sqrt(R)
        assert abs(m - ref) < 4 * se + 1e-9 * ref, (m, ref, se)
        assert se < 1e-3 * ref
    # the pdf integrates to one (midpoint rule on a fine grid in cos θ, φ)
    n = 512
    cz = 1 - 2 * (np.arange(n) + 0.5) / n
    ph = 2 * math.pi * (np.arange(2 * n) + 0.5) / (2 * n)
    C, P = np.meshgrid(cz, ph, indexing="ij")
    S = np.sqrt(1 - C**2)
    d = np.stack([S * np.cos(P), S * np.sin(P), C], -1).reshape(-1, 3)
    mass = sky.pdf(d).mean() * 4 * math.pi
    disc = sky._p_disc if kind == "disc" else 0.0  # the grid cannot resolve the 0.27° disc
    assert abs(mass - 1) < 2e-3 + disc


def test_ground_follows_the_cie_convention():
    sky = cie_sky(
        "clear",
        SUN,
        diffuse_horizontal_lx=15000.0,
        direct_normal_lx=80000.0,
        ground_reflectance=0.25,
    )
    e_h = 15000.0 + 80000.0 * math.sin(math.radians(35.0))
    assert abs(sky.global_horizontal_lx / e_h - 1) < 1e-12
    np.testing.assert_allclose(
        sky.radiance(np.array([[0, 0, -1.0], [0.6, 0, -0.8]])), 0.25 * e_h / math.pi, rtol=1e-12
    )
    assert sky.sun_light().illuminance_lx == 80000.0
    np.testing.assert_allclose(sky.sun_light().direction, -SUN)
    black = cie_sky("clear", SUN, diffuse_horizontal_lx=15000.0, ground="none")
    assert black.radiance(np.array([[0, 0, -1.0]]))[0] == 0.0 and black.sun_light() is None


def test_kittler_sun():
    # T_v = 1 (clean, dry), sun at the zenith: 133.8 klx · exp(−1/9.943)
    m = 1 / (1 + 0.15 * 93.885**-1.253)
    assert (
        abs(kittler_direct_normal_lx(90.0, 1.0) - 133800 * math.exp(-m / (9.9 + 0.043 * m))) < 1e-9
    )
    assert kittler_direct_normal_lx(-1.0, 3.0) == 0.0


def open_plane(sky, sensors=()):
    V = np.array([[-5, -5, 0], [5, -5, 0], [5, 5, 0], [-5, 5, 0]], float)
    P = np.array([s[0] for s in sensors]).reshape(-1, 3)
    N = np.array([s[1] for s in sensors]).reshape(-1, 3)
    lights = [sky.sun_light()] if sky.sun_light() is not None else []
    return Scene(V, [[0, 1, 2], [0, 2, 3]], 0, [Material("w", 0.5)], lights, P, N, environment=sky)


def test_photons_and_gathers_read_the_analytic_sky():
    """An unobstructed plane under the clear sky (black ground below): the photons (weighted
    by L/pdf) deposit E_dh on its top face, the gather at a sensor on it reads E_dh."""
    sky = cie_sky("clear", SUN, diffuse_horizontal_lx=10000.0, ground="none")
    sc = open_plane(sky, [([0.5, 0.2, 0.0], [0, 0, 1.0])])
    R = 8
    res = simulate(sc, Settings(photons=R << 14, scrambles=R, seed=4, gather_rays=2048))
    area = sc.area
    top = (res.triangle_secondary_lx[:, 0] * area).sum() / area.sum()
    se = math.sqrt(((res.triangle_stderr_lx[:, 0] * area) ** 2).sum()) / area.sum()
    assert abs(top - 10000.0) < 4 * se and se < 0.01 * 10000.0, (top, se)
    assert np.all(res.triangle_secondary_lx[:, 1] == 0)  # black ground below
    E, s = res.sensor_illuminance_lx[0], res.sensor_stderr_lx[0]
    assert abs(E - 10000.0) < 4 * s + 1e-6 * 10000 and s < 0.01 * 10000, (E, s)


SCENE = {
    "luxmap_scene": 1,
    "materials": {"w": {"diffuse": 0.5}},
    "meshes": [
        {"material": "w", "vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0]], "triangles": [[0, 1, 2]]}
    ],
    "sensors": [{"position": [0.2, 0.2, 0], "normal": [0, 0, 1]}],
}


def with_sky(sky):
    return dict(SCENE, sky=sky)


def test_scene_file_sky_keys():
    sc = scene_from_dict(
        with_sky({"model": "cie", "type": "overcast", "diffuse_horizontal_lx": 10000})
    )
    assert abs(sc.environment.diffuse_horizontal_lx - 10000) < 1e-9 and sc.lights == []
    sc = scene_from_dict(
        with_sky(
            {
                "type": "clear",
                "sun": {
                    "latitude_deg": 48.85,
                    "longitude_deg": 2.35,
                    "datetime": "2026-06-21T14:00",
                    "utc_offset_h": 2,
                },
                "zenith_luminance_cdm2": 6000,
                "direct_normal_lx": 75000,
                "ground_reflectance": 0.3,
            }
        )
    )
    sky = sc.environment
    assert sky.zenith_luminance_cdm2 == 6000 and len(sc.lights) == 1 and sc.lights[0].parallel
    assert 55 < sky.sun_altitude_deg < 65 and 180 < sky.sun_azimuth_deg < 240
    sc = scene_from_dict(
        with_sky(
            {
                "type": 7,
                "sun": {"altitude_deg": 40, "azimuth_deg": 90},
                "zenith_luminance_cdm2": 3000,
                "sun_as": "none",
                "north_offset_deg": 90,
            }
        )
    )
    np.testing.assert_allclose(
        sc.environment.sun_direction,  # east turned to −y
        direction_from_angles(40, 180),
        atol=1e-12,
    )


@pytest.mark.parametrize(
    "sky,message",
    [
        ({"type": "overcast"}, 'give exactly one normalisation, "zenith_luminance_cdm2"'),
        (
            {
                "type": "clear",
                "sun": {"altitude_deg": -3, "azimuth_deg": 10},
                "zenith_luminance_cdm2": 1,
            },
            "the sun is below the horizon",
        ),
        (
            {
                "type": 12,
                "sun": {
                    "latitude_deg": 95,
                    "longitude_deg": 0,
                    "datetime": "2026-06-21T12:00",
                    "utc_offset_h": 0,
                },
                "zenith_luminance_cdm2": 1,
            },
            "latitude_deg = 95 is beyond ±90",
        ),
        (
            {"type": 16, "zenith_luminance_cdm2": 1},
            'sky "type" must be 1…15, "overcast" or "clear"',
        ),
        ({"type": 12, "zenith_luminance_cdm2": 1}, "depends on the sun"),
        (
            {
                "type": "clear",
                "sun": {"altitude_deg": 30, "azimuth_deg": 0},
                "zenith_luminance_cdm2": 1,
                "sun_as": "parallel",
            },
            "needs the sun's illuminance",
        ),
        (
            {"type": 1, "zenith_luminance_cdm2": 1, "ground": "grass"},
            '"ground" must be one of cie, none',
        ),
    ],
)
def test_bad_sky_input(sky, message):
    with pytest.raises(SceneError, match=message.replace("(", r"\(").replace(")", r"\)")):
        scene_from_dict(with_sky(sky))


def test_time_zone_far_from_longitude_warns():
    with pytest.warns(UserWarning, match="utc_offset_h = -5 h is"):
        sc = scene_from_dict(
            with_sky(
                {
                    "type": "clear",
                    "zenith_luminance_cdm2": 5000,
                    "sun": {
                        "latitude_deg": 48.85,
                        "longitude_deg": 2.35,
                        "datetime": "2026-06-21T09:00",
                        "utc_offset_h": -5,
                    },
                }
            )
        )
    assert any("utc_offset_h" in w for w in sc.warnings)


def test_cli_rejects_a_bad_sky_with_exit_2(tmp_path):
    p = tmp_path / "s.json"
    p.write_text(json.dumps(with_sky({"type": "overcast"})))
    out = tmp_path / "r.json"
    r = subprocess.run(
        [sys.executable, "-m", "luxmap.core", "run", str(p), "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and "normalisation" in r.stderr and not out.exists()
    assert len(r.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("dni,dhi", [(0.0, 150.0), (200.0, 220.0), (750.0, 95.0)])
def test_perez_normalisation_and_illuminance_input(dni, dhi):
    sun = direction_from_angles(50.0, 120.0)
    sky = perez_sky(sun, dni, dhi, ground="none")
    assert (
        abs(sky.zenith_luminance_cdm2 * sun_centred_integral(sky) / sky.diffuse_horizontal_lx - 1)
        < 1e-8
    )
    # the same sky from its illuminances: the efficacies inverted back to the irradiances
    back = perez_sky(
        sun,
        direct_normal_lx=sky.direct_normal_lx,
        diffuse_horizontal_lx=sky.diffuse_horizontal_lx,
        ground="none",
    )
    assert abs(back.perez["diffuse_horizontal_wm2"] / dhi - 1) < 1e-6
    assert abs(back.perez["direct_normal_wm2"] - dni) < 1e-6 * max(dni, 1)
    np.testing.assert_allclose(back.perez["coefficients"], sky.perez["coefficients"], rtol=1e-6)


def test_perez_scene_keys_and_bad_input():
    sc = scene_from_dict(
        with_sky(
            {
                "model": "perez",
                "sun": {"altitude_deg": 40, "azimuth_deg": 150},
                "direct_normal_wm2": 600,
                "diffuse_horizontal_wm2": 120,
            }
        )
    )
    assert sc.environment.model == "perez" and len(sc.lights) == 1
    assert 90 < sc.lights[0].illuminance_lx / 600 < 110  # lm/W, Perez 1990
    with pytest.raises(SceneError, match="the sun is below the horizon"):
        scene_from_dict(
            with_sky(
                {
                    "model": "perez",
                    "sun": {"altitude_deg": -2, "azimuth_deg": 0},
                    "direct_normal_wm2": 0,
                    "diffuse_horizontal_wm2": 10,
                }
            )
        )
    with pytest.raises(SceneError, match='needs "direct_normal_wm2" and "diffuse_horizontal_wm2"'):
        scene_from_dict(with_sky({"model": "perez", "sun": {"altitude_deg": 30, "azimuth_deg": 0}}))
    with pytest.raises(SceneError, match='"diffuse_horizontal_wm2" must be > 0'):
        scene_from_dict(
            with_sky(
                {
                    "model": "perez",
                    "sun": {"altitude_deg": 30, "azimuth_deg": 0},
                    "direct_normal_wm2": 500,
                    "diffuse_horizontal_wm2": 0,
                }
            )
        )


def roof_light_room(diffuse=0.0, hole=1.0, height=3.0):
    """A 4 × 4 × `height` m room (normals inward) with a `hole` × `hole` m opening in the
    middle of its roof; sensors on the floor at the centre and 1 m off it, facing up."""
    W = 2.0
    quads = [  # floor, 4 walls (inward), roof as 4 strips around the hole
        [(-W, -W, 0), (W, -W, 0), (W, W, 0), (-W, W, 0)],
        [(-W, -W, 0), (-W, -W, height), (W, -W, height), (W, -W, 0)],
        [(W, -W, 0), (W, -W, height), (W, W, height), (W, W, 0)],
        [(W, W, 0), (W, W, height), (-W, W, height), (-W, W, 0)],
        [(-W, W, 0), (-W, W, height), (-W, -W, height), (-W, -W, 0)],
    ]
    h = hole / 2
    z = height
    for x0, y0, x1, y1 in [(-W, -W, W, -h), (-W, h, W, W), (-W, -h, -h, h), (h, -h, W, h)]:
        quads.append([(x0, y0, z), (x0, y1, z), (x1, y1, z), (x1, y0, z)])  # facing down
    V, F = [], []
    for q in quads:
        k = len(V)
        V += q
        F += [[k, k + 1, k + 2], [k, k + 2, k + 3]]
    return {
        "luxmap_scene": 1,
        "materials": {"m": {"diffuse": diffuse}},
        "meshes": [{"material": "m", "vertices": V, "triangles": F}],
        "sensors": [
            {"position": [0, 0, 0], "normal": [0, 0, 1]},
            {"position": [1, 0.5, 0], "normal": [0, 0, 1]},
        ],
        "sky": {"type": "overcast", "diffuse_horizontal_lx": 10000, "ground": "none"},
    }


def opening_reference_percent(x, y, hole=1.0, height=3.0):
    """DF (%) at floor point (x, y) under the Moon–Spencer sky through the roof opening:
    ∫∫ L(Z) cos Z dω over the opening, L = L_z (1 + 2 cos Z)/3, L_z = E_h / (7π/9)."""
    lz = 1.0 / (7 * math.pi / 9)
    h = hole / 2

    def f(v, u):
        r = math.sqrt((u - x) ** 2 + (v - y) ** 2 + height**2)
        c = height / r
        return lz * (1 + 2 * c) / 3 * c * height / r**3

    val, _ = integrate.dblquad(f, -h, h, -h, h, epsabs=1e-13, epsrel=1e-11)
    return 100.0 * val


@pytest.mark.slow
def test_daylight_factor_and_sky_component_from_the_cli(tmp_path):
    p = tmp_path / "room.json"
    p.write_text(json.dumps(roof_light_room(diffuse=0.6, hole=2.0)))
    out = tmp_path / "r.json"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "luxmap.core",
            "run",
            str(p),
            "--photons",
            "5e4",
            "--scrambles",
            "8",
            "--gather-rays",
            "2048",
            "--daylight-factor",
            "--sky-component",
            "--out",
            str(out),
            "--quiet",
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    d = json.loads(out.read_text())["daylight"]
    assert d["unobstructed_horizontal_lx"] == 10000.0
    for i, (x, y) in enumerate([(0, 0), (1, 0.5)]):
        ref = opening_reference_percent(x, y, hole=2.0)
        sc, se = d["sky_component_percent"][i], d["sky_component_stderr_percent"][i]
        assert abs(sc - ref) < 4 * se and se < 0.05 * ref, (i, sc, ref, se)
        # walls of ρ 0.6 add an internally reflected component
        assert d["daylight_factor_percent"][i] > sc + 4 * d["daylight_factor_stderr_percent"][i]
    df = d["daylight_factor_percent"]
    assert abs(d["mean_percent"] - np.mean(df)) < 1e-12 and d["min_percent"] == min(df)
    assert abs(d["uniformity"] - min(df) / np.mean(df)) < 1e-12


def test_daylight_factor_needs_the_overcast_sky(tmp_path):
    scene = roof_light_room()
    scene["sky"] = {
        "type": "clear",
        "sun": {"altitude_deg": 40, "azimuth_deg": 180},
        "zenith_luminance_cdm2": 5000,
    }
    p = tmp_path / "room.json"
    p.write_text(json.dumps(scene))
    out = tmp_path / "r.json"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "luxmap.core",
            "run",
            str(p),
            "--daylight-factor",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and not out.exists()
    assert "a daylight factor needs the CIE overcast sky" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("kind", ["overcast", *range(1, 16), "perez"])
def test_skies_pickle_as_they_are(kind):
    """A sky travels to Dask workers inside the bake's payload by pickle: every CIE type and
    the Perez sky round-trip with the same luminance in every direction, bit for bit (their
    relative-luminance functions were closures, which pickle refuses: a cluster bake of any
    daylight scene failed with "Can't pickle local object 'cie_relative.<locals>.relative'")."""
    import pickle

    if kind == "perez":
        sky = perez_sky(SUN, 700.0, 120.0)
    else:
        sky = cie_sky(kind, SUN, diffuse_horizontal_lx=15000.0, direct_normal_lx=60000.0)
    back = pickle.loads(pickle.dumps(sky, protocol=pickle.HIGHEST_PROTOCOL))
    d = qmc.Sobol(3, seed=4).random(256) * 2 - 1
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    np.testing.assert_array_equal(back.radiance(d), sky.radiance(d))
    assert back.total_flux_lm == sky.total_flux_lm
