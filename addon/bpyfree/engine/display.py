"""What the engine shows: luminance (cd/m²) with an exposure, or luminance / illuminance
(lx) in false colour with a legend; the images are scene-linear RGBA (false colours are
sRGB colours stored linear, exact with the Standard view transform). bpy-free.

False colour carries its legend drawn into the image (core/output/legend.py, top right,
sized with the image height; off with `legend=False`, and the viewport draws its own with
blf instead). Iso-lines (`iso_lines`) are drawn from the per-pixel field's sub-pixel
crossings at `iso_levels` (in the shown unit; empty: the legend's tick values); in F12's
False Colour Illuminance, iso-lux lines run on the surfaces instead, from the map's
per-vertex field (`surface_iso_lines`), and on the calculation grids from their written
readings (`surface_lines_for(grids=…)`). Only the
Combined image changes: the photometric passes hold the values. `DisplayImage.metadata`
says how to read the picture (the false-colour range, or the luminance display's key
luminance shown as 18 % grey), for image headers and stamps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ....core.io import images
from ....core.output import contours, falsecolor, legend

MID_GREY = 0.18


@dataclass(frozen=True)
class DisplaySettings:
    mode: str = "LUMINANCE"  # LUMINANCE | FALSE_COLOR | ILLUMINANCE
    auto_exposure: bool = True
    key_cdm2: float = 50.0
    scale: str = "log"
    cmap: str = "viridis"
    auto_range: bool = True
    range_min: float = 10.0
    range_max: float = 1000.0
    legend: bool = True  # draw the false-colour legend into the image
    iso_lines: bool = False
    iso_levels: tuple = ()  # in the shown unit; () = the legend's ticks

    @classmethod
    def from_scene(cls, scene) -> DisplaySettings:
        s = scene.luxmap
        try:
            levels = contours.parse_levels(getattr(s, "engine_iso_levels", ""))
        except ValueError:
            levels = ()  # the panel shows the sentence (ui.py)
        return cls(
            s.engine_display,
            bool(s.engine_auto_exposure),
            float(s.engine_key_cdm2),
            s.scale.lower(),
            s.cmap,
            bool(s.auto_range),
            float(s.range_min),
            float(s.range_max),
            bool(getattr(s, "engine_legend", True)),
            bool(getattr(s, "engine_iso_lines", False)),
            levels,
        )


@dataclass
class DisplayImage:
    rgba: np.ndarray  # (H, W, 4) float32, scene-linear, row 0 at the top
    legend: object  # falsecolor.Legend or None
    text: str  # what is shown, with units
    metadata: dict = None  # images.display_metadata: range or exposure key
    layout: object = None  # legend.LegendLayout of the legend drawn in, or None
    iso_levels: tuple = ()  # the iso-line levels drawn


def srgb_to_linear(c):
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def auto_key(luminance) -> float:
    """Geometric mean of the positive luminances (cd/m²): the auto exposure's 18 % grey."""
    v = np.asarray(luminance, dtype=np.float64).ravel()
    v = v[np.isfinite(v) & (v > 0)]
    return float(np.exp(np.mean(np.log(v)))) if v.size else 1.0


def value_range(values, ds: DisplaySettings) -> tuple[float, float]:
    if ds.auto_range:
        return falsecolor.auto_range(values, ds.scale)
    return falsecolor.fixed_range(ds.range_min, ds.range_max, ds.scale)


ISO_RGB_FALSE_COLOR = (1.0, 1.0, 1.0)  # display values
ISO_RGB_LUMINANCE = (1.0, 0.35, 0.0)  # scene-linear, over the grey image


def surface_iso_lines(
    rgb,
    project,
    rays_to,
    occluded,
    corners,
    normals,
    areas,
    leaf_lx,
    levels,
    colour=ISO_RGB_FALSE_COLOR,
    width_px=None,
    field=None,
) -> int:
    """Iso-lux lines on the surfaces, drawn into the (H, W, 3) image: marching triangles
    over the map's elements with their illuminance welded to per-vertex values
    (contours.element_vertex_field; the side facing the viewer), the 3D segments sampled
    ¼ px apart in the image, projected with `project(points) -> (xy, in_front)`, and kept
    where `occluded(origins, directions, distances)` finds nothing along
    `rays_to(points) -> (origins, unit directions, distances)` from the viewer to them.
    corners (L, 3, 3) m, normals (L, 3), areas (L,), leaf_lx (L, 2) [front, back].
    `field`: a precomputed element_vertex_field result. Returns the pixels set."""
    H = rgb.shape[0]
    width = max(1.0, H / 360.0) if width_px is None else float(width_px)
    corners = np.asarray(corners, dtype=np.float64)
    L = len(corners)
    pts, tris, vf = (
        field if field is not None else contours.element_vertex_field(corners, leaf_lx, areas)
    )
    o, d, _ = rays_to(corners.mean(1))
    back = np.einsum("ij,ij->i", np.asarray(normals), d) > 0  # seen from behind
    P = pts[tris].reshape(-1, 3)
    T = np.arange(3 * L).reshape(L, 3)
    f = vf[tris, back.astype(np.int64)[:, None]].reshape(-1)
    return sum(
        draw_world_segments(
            rgb, project, rays_to, occluded, contours.triangle_segments(P, T, f, lv), colour, width
        )
        for lv in levels
    )


def draw_world_segments(rgb, project, rays_to, occluded, seg, colour, width: float) -> int:
    """3D segments (N, 2, 3) m drawn into the (H, W, 3) image where the viewer sees them:
    sampled ¼ px apart in the image, projected, and kept where nothing stands between the
    viewer and the point (see surface_iso_lines). Returns the pixels set."""
    if len(seg) == 0:
        return 0
    H = rgb.shape[0]
    xy_end, _ = project(seg.reshape(-1, 3))
    xy_end = xy_end.reshape(-1, 2, 2)
    px_len = np.linalg.norm(xy_end[:, 1] - xy_end[:, 0], axis=1)
    p3 = contours.sample_segments(seg, 0.25, lengths=np.minimum(px_len, 4.0 * H))
    xy, front = project(p3)
    o, d, dist = rays_to(p3)
    ok = front & (dist > 0) & np.isfinite(xy).all(1)
    vis = np.zeros(len(p3), bool)
    vis[ok] = ~occluded(o[ok], d[ok], dist[ok] * (1 - 1e-4))
    return contours.draw_points(rgb, xy[vis], colour, width)


def surface_lines_for(renderer, camera, cache: dict | None = None, grids=()):
    """display_image's `surface` for an image of `camera` over `renderer`'s map: a core
    Camera (perspective or orthographic), the render border's CropCamera of one, or the
    viewport's ViewCamera; None for others (panoramic: the image-space lines are drawn).
    The welded field is computed once and kept in `cache` (a dict, keyed by the map) when
    given, else once per call of this function. `grids`: per-vertex fields (points (V, 3)
    m, triangles (n, 3), lx (V,)) of the calculation grids (addon/blender/writeback.grid_fields:
    their written readings), whose iso-lux lines are drawn too, hidden the same way."""
    inner = getattr(camera, "camera", camera)
    dx, dy = getattr(camera, "x0", 0), getattr(camera, "y0", 0)
    if hasattr(inner, "world_to_image") and getattr(inner, "type", "PERSP") == "PERSP":
        eye = np.asarray(inner.position, dtype=np.float64)

        def project(points):
            xy, front = inner.world_to_image(points)
            return xy - np.array([dx, dy], dtype=np.float64), front
    elif hasattr(inner, "view_matrix") and getattr(inner, "is_perspective", False):
        M = inner.window_matrix @ inner.view_matrix
        k = float(inner.unit_scale)
        eye = np.linalg.inv(inner.view_matrix)[:3, 3] * k
        Wc, Hc = inner.width, inner.height

        def project(points):
            q = np.column_stack([np.asarray(points) / k, np.ones(len(points))]) @ M.T
            w = q[:, 3]
            with np.errstate(divide="ignore", invalid="ignore"):
                x = (q[:, 0] / w + 1.0) * 0.5 * Wc
                y = (1.0 - q[:, 1] / w) * 0.5 * Hc
            return np.stack([x, y], 1), w > 0
    else:
        return None

    def rays_to(points):
        d = np.asarray(points, dtype=np.float64) - eye
        dist = np.linalg.norm(d, axis=1)
        return np.broadcast_to(eye, d.shape).copy(), d / np.maximum(dist, 1e-300)[:, None], dist

    imap = renderer.imap
    leaf_lx = renderer.map_direct_lx + renderer.secondary_lx
    cache = {} if cache is None else cache
    key = (id(imap), id(renderer.secondary_lx))

    def draw(rgb, levels):
        if cache.get("key") != key:
            cache["key"] = key
            cache["field"] = contours.element_vertex_field(
                imap.leaf_corners, leaf_lx, imap.leaf_area
            )
        n = surface_iso_lines(
            rgb,
            project,
            rays_to,
            renderer.tracer.occluded,
            imap.leaf_corners,
            imap.leaf_normal,
            imap.leaf_area,
            leaf_lx,
            levels,
            field=cache["field"],
        )
        width = max(1.0, rgb.shape[0] / 360.0)
        for P, T, f in grids:
            n += sum(
                draw_world_segments(
                    rgb,
                    project,
                    rays_to,
                    renderer.tracer.occluded,
                    contours.triangle_segments(P, T, f, lv),
                    ISO_RGB_FALSE_COLOR,
                    width,
                )
                for lv in levels
            )
        return n

    return draw


def display_image(
    luminance, illuminance, ds: DisplaySettings, draw_legend: bool = True, surface=None
) -> DisplayImage:
    """The (H, W) luminance (cd/m²) and illuminance (lx) as shown under `ds`; the legend is
    drawn in when `ds.legend` and `draw_legend` (the viewport passes False: its overlay
    draws the legend with blf). `surface(rgb, levels)`: draws the iso-lux lines on the
    surfaces (surface_iso_lines, F12) in False Colour Illuminance instead of lines from
    the per-pixel illuminance."""
    L = np.asarray(luminance, dtype=np.float64)
    rgba = np.ones(L.shape + (4,), dtype=np.float32)
    if ds.mode == "LUMINANCE":
        key = auto_key(L) if ds.auto_exposure else max(ds.key_cdm2, 1e-12)
        grey = MID_GREY / key * L
        levels = ()
        if ds.iso_lines:
            levels = ds.iso_levels or tuple(
                falsecolor.tick_values(*falsecolor.auto_range(L, "log"))
            )
            rgb = np.repeat(grey[..., None], 3, axis=2)
            contours.draw_iso_lines(rgb, L, levels, ISO_RGB_LUMINANCE)
            rgba[..., :3] = rgb
        else:
            rgba[..., :3] = grey[..., None]
        how = "auto exposure" if ds.auto_exposure else "fixed exposure"
        exposure = (
            "auto: the geometric mean luminance shown as 18 % grey"
            if ds.auto_exposure
            else "fixed: the key luminance shown as 18 % grey"
        )
        return DisplayImage(
            rgba,
            None,
            f"Luminance, 18 % grey = {falsecolor.format_value(key)} cd/m² ({how})",
            images.display_metadata(key_cdm2=key, exposure=exposure, quantity="luminance (cd/m2)"),
            None,
            tuple(levels),
        )
    if ds.mode == "ILLUMINANCE":
        values, unit, name = np.asarray(illuminance, dtype=np.float64), "lx", "Illuminance"
    else:
        values, unit, name = L, "cd/m²", "Luminance"
    vmin, vmax = value_range(values, ds)
    lg = falsecolor.legend(vmin, vmax, ds.scale, ds.cmap, unit=unit)
    rgb = falsecolor.colorize(values, vmin, vmax, ds.scale, ds.cmap)
    levels = (ds.iso_levels or lg.values) if ds.iso_lines else ()
    if levels and surface is not None and ds.mode == "ILLUMINANCE":
        surface(rgb, levels)
    elif levels:
        contours.draw_iso_lines(rgb, values, levels, ISO_RGB_FALSE_COLOR)
    layout = None
    if ds.legend and draw_legend:
        layout = legend.inset_legend(rgb, lg, iso_values=levels, iso_rgb=ISO_RGB_FALSE_COLOR)
    rgba[..., :3] = srgb_to_linear(rgb)
    return DisplayImage(
        rgba,
        lg,
        f"{name} (false colour, {ds.scale}, "
        f"{falsecolor.format_value(vmin)}–{falsecolor.format_value(vmax)} {unit})",
        images.display_metadata(lg, quantity=f"{name.lower()} false colour"),
        layout,
        tuple(levels),
    )
