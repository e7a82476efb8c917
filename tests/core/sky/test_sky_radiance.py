"""Cross-checks of sky/standard.py against Radiance 6 (gensky, gendaylit, rtrace from the pyradiance
wheel, an independent implementation): luminance in many directions, Perez coefficients,
efficacies and normalisations. Skipped when pyradiance (dev extra) is not installed."""

import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from luxmap.core.sky.solar import direction_from_angles
from luxmap.core.sky.standard import cie_sky, perez_sky

pyradiance = pytest.importorskip("pyradiance")
ROOT = Path(pyradiance.__file__).parent
BIN, LIB = ROOT / "bin", ROOT / "lib"
if not (BIN / "gensky").exists() or not (BIN / "rtrace").exists():
    pytest.skip("pyradiance has no Radiance binaries here", allow_module_level=True)

GLOW = """
skyfunc glow skyglow
0
0
4 1 1 1 0

skyglow source sky
0
0
4 0 0 1 180

skyglow source ground
0
0
4 0 0 -1 180
"""


def radiance(tmp_path, program, args, directions):
    """Radiance's sky description from `program args` and the luminance rtrace sees along
    `directions` (N, 3) from the origin (first channel; -O 2 / gensky units as given)."""
    env = dict(
        os.environ, RAYPATH=f".{os.pathsep}{LIB}", PATH=f"{BIN}{os.pathsep}{os.environ['PATH']}"
    )
    desc = subprocess.run(
        [str(BIN / program), *map(str, args)], capture_output=True, text=True, env=env, check=True
    ).stdout
    (tmp_path / "sky.rad").write_text(desc + GLOW)
    with open(tmp_path / "sky.oct", "wb") as f:
        subprocess.run([str(BIN / "oconv"), "sky.rad"], cwd=tmp_path, stdout=f, env=env, check=True)
    rays = "\n".join(f"0 0 0 {x:.12f} {y:.12f} {z:.12f}" for x, y, z in directions) + "\n"
    out = subprocess.run(
        [str(BIN / "rtrace"), "-h", "-w", "-ab", "0", "-ov", "sky.oct"],
        cwd=tmp_path,
        input=rays,
        capture_output=True,
        text=True,
        env=env,
        check=True,
    ).stdout
    vals = np.array([float(line.split()[0]) for line in out.strip().splitlines()])
    return desc, vals


def brightfunc_args(desc):
    lines = desc.split("brightfunc skyfunc")[1].strip().splitlines()
    return [float(v) for v in lines[2].split()[1:]]


def directions(sun, n=400, min_z=0.05, away_deg=2.0):
    g = np.random.default_rng(7)
    d = g.normal(size=(4 * n, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    d = d[(d[:, 2] > min_z) & (d @ sun < math.cos(math.radians(away_deg)))][:n]
    return np.vstack([[0, 0, 1.0], d])


def blend(dz, sky, ground):
    """skybright.cal's smooth hand-over to the ground near the horizon."""
    a, b = (dz + 1.01) ** 10, (dz + 1.01) ** -10
    return (a * sky + b * ground) / (a + b)


def test_overcast_matches_gensky_c(tmp_path):
    sun = direction_from_angles(35.0, 200.0)  # Radiance: 20° west of south
    d = directions(sun)
    d = np.vstack([d, [[0.3, 0.2, -0.9], [0, -0.5, -0.85]]])  # below: the ground alone
    d /= np.linalg.norm(d, axis=1)[:, None]
    desc, L = radiance(tmp_path, "gensky", ["-ang", 35, 20, "-c", "-B", 100, "-g", 0.2], d)
    sky = cie_sky("overcast", sun, diffuse_horizontal_lx=100.0, ground_reflectance=0.2)
    ground = sky.ground_luminance_cdm2
    assert abs(brightfunc_args(desc)[2] / ground - 1) < 1e-3  # ρ E_h / π
    ours = np.where(d[:, 2] > 0, blend(d[:, 2], sky.radiance(d), ground), blend(d[:, 2], 0, ground))
    np.testing.assert_allclose(L, ours, rtol=1e-3)  # gensky prints 4 significant digits


@pytest.mark.parametrize("alt,azr", [(35.0, 20.0), (62.0, -75.0), (15.0, 140.0)])
def test_clear_matches_gensky_plus_s(tmp_path, alt, azr):
    sun = direction_from_angles(alt, 180.0 + azr)
    d = directions(sun)
    desc, L = radiance(tmp_path, "gensky", ["-ang", alt, azr, "+s", "-b", 20], d)
    args = brightfunc_args(desc)
    np.testing.assert_allclose(args[-3:], sun, atol=2e-6)  # the same sun direction
    sky = cie_sky("clear", sun, zenith_luminance_cdm2=20.0, ground="none")
    ours = blend(d[:, 2], sky.radiance(d), args[2])
    # gensky prints its normalisation to 4 digits (its zenith reads 19.99 for 20): compare
    # relative to the zenith; it also takes 0.91 for 1 − 10 e^{−3π/2} = 0.91017
    np.testing.assert_allclose(L / L[0], ours / ours[0], rtol=4e-4)
    assert abs(L[0] / 20.0 - 1) < 1e-3


@pytest.mark.parametrize("dni,dhi", [(0.0, 200.0), (150.0, 250.0), (600.0, 120.0), (850.0, 80.0)])
def test_perez_matches_gendaylit(tmp_path, dni, dhi):
    alt, azr = 40.0, -30.0
    sun = direction_from_angles(alt, 180.0 + azr)
    d = directions(sun)
    desc, L = radiance(tmp_path, "gendaylit", ["-ang", alt, azr, "-W", dni, dhi, "-O", 2], d)
    args = brightfunc_args(desc)
    # gendaylit -ang leaves the day number 0: Spencer's eccentricity for day 0
    g = -2 * math.pi / 365
    ecc = (
        1.00011
        + 0.034221 * math.cos(g)
        + 0.00128 * math.sin(g)
        + 0.000719 * math.cos(2 * g)
        + 0.000077 * math.sin(2 * g)
    )
    sky = perez_sky(sun, dni, dhi, eccentricity=ecc, ground="none")
    np.testing.assert_allclose(sky.perez["coefficients"], args[2:7], atol=2e-6)
    # the relative distribution, blended with gendaylit's own ground as rtrace sees it
    rel = sky.radiance(d) / sky.zenith_luminance_cdm2
    rad_rel = (L - 0) / L[0]
    ours = blend(d[:, 2], rel * L[0], args[1]) / L[0]
    np.testing.assert_allclose(rad_rel, ours, rtol=2e-4)
    # normalisation: gendaylit 2.5 integrates the same l on 145 points (integ_lv, weight
    # 2π/145 each); undo that rule to recover its E_dh, compare with ours (efficacy × W/m²)
    th = np.repeat([84, 72, 60, 48, 36, 24, 12, 0], [30, 30, 24, 24, 18, 12, 6, 1]).astype(float)
    ph = np.concatenate([np.arange(0, 360, s) for s in (12, 12, 15, 15, 20, 30, 60)] + [[0.0]])
    a, b, c, dd, e = args[2:7]
    zs = math.radians(90 - alt)
    t, p = np.radians(th), np.radians(ph)
    gam = np.arccos(np.clip(np.cos(zs) * np.cos(t) + np.sin(zs) * np.sin(t) * np.cos(p), -1, 1))
    lv = (1 + a * np.exp(b / np.cos(t))) * (1 + c * np.exp(dd * gam) + e * np.cos(gam) ** 2)
    e_dh_gendaylit = args[0] * float(np.sum(lv * np.cos(t))) * 2 * math.pi / 145
    assert abs(e_dh_gendaylit / sky.diffuse_horizontal_lx - 1) < 1e-3
    if dni > 0:
        solar = float(desc.split("void light solar")[1].split()[3])
        e_vn_gendaylit = solar * 2 * math.pi * (1 - math.cos(math.radians(0.2665)))
        assert abs(e_vn_gendaylit / sky.direct_normal_lx - 1) < 1e-3
