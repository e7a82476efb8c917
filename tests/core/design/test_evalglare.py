"""An independent check of DGP: Radiance's evalglare (pyradiance, when installed) on the same
synthetic angular-fisheye picture as tests/core/design/test_glare.py."""

import math

import numpy as np
import pytest

pr = pytest.importorskip("pyradiance")

from luxmap.core.design.glare import image_glare  # noqa: E402
from tests.fixtures.glare_views import fisheye, sky_with_disc

RADIANCE_EFFICACY = 179.0  # lm/W: Radiance's luminance = 179 · (0.265 R + 0.670 G + 0.065 B)


def write_rgbe(path, L_cdm2, view):
    """A flat (uncompressed) Radiance picture of grey radiance L/179, top row first."""
    v = np.asarray(L_cdm2, float) / RADIANCE_EFFICACY
    m, e = np.frexp(v)
    rgbe = np.zeros(v.shape + (4,), np.uint8)
    ok = v > 1e-32
    mant = np.where(ok, np.floor(m * 256.0), 0).astype(np.uint8)
    rgbe[..., 0] = rgbe[..., 1] = rgbe[..., 2] = mant
    rgbe[..., 3] = np.where(ok, e + 128, 0).astype(np.uint8)
    H, W = v.shape
    with open(path, "wb") as f:
        f.write(f"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\nVIEW= {view}\n\n-Y {H} +X {W}\n".encode())
        f.write(rgbe.tobytes())


def test_dgp_agrees_with_evalglare(tmp_path):
    cam = fisheye("FISHEYE_EQUIDISTANT", 601)
    L_b, L_s, alpha, sigma0 = 200.0, 30000.0, 4.0, 20.0
    s0 = math.radians(sigma0)
    centre = np.array([math.cos(s0), 0.0, math.sin(s0)])
    img = sky_with_disc(cam, L_b, L_s, centre, alpha, sub=1)
    ours = image_glare(img, cam, threshold_cdm2=2000.0)
    pic = tmp_path / "sky.hdr"
    write_rgbe(pic, img, "-vta -vp 0 0 1.2 -vd 1 0 0 -vu 0 0 1 -vh 180 -vv 180")
    out = pr.evalglare(str(pic), detailed=True, threshold=2000.0, peak_extraction=False).decode()
    names, values = out.strip().splitlines()[-1].split(":")
    r = dict(zip(names.split(","), (float(x) for x in values.split())))
    # RGBE keeps 8 mantissa bits (truncated: the picture's luminances are ~0.2 % low)
    assert ours.vertical_lx == pytest.approx(r["E_v"], rel=0.005)
    assert ours.source_solid_angle_sr == pytest.approx(r["omega_sources"], rel=0.005)
    # evalglare takes one position index per source (at its centroid), we one per pixel
    assert ours.dgp == pytest.approx(r["dgp"], abs=0.005)
