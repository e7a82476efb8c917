"""Luxmap's properties on Blender datablocks (saved in the .blend file).

Scene.luxmap          bake, display and render-engine settings
Scene.luxmap_result   summary of the last bake (statistics, legend, warnings)
Object.luxmap         calculation surface flag, portal flag, result-object marker
Material.luxmap       measured-value override
Light.luxmap          intensity override (cd or lm) instead of Blender watts, or an
                      IES / EULUMDAT file
Scene.luxmap_sky      a standard sky (CIE general skies, Perez) with its sun (addon/blender/sky.py)
"""

import math

import bpy
from bpy.props import (
    BoolProperty,
    CollectionProperty,
    EnumProperty,
    FloatProperty,
    FloatVectorProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)

from ..bpyfree.annual_display import ANNUAL_METRICS
from .sky import CIE_ITEMS


def _recolor(self, context):
    from . import writeback

    try:
        writeback.recolor(context.scene)
    except Exception as exc:  # a display update must never break the UI
        print(f"Luxmap: recolour failed: {exc}")


def _redraw_viewports(self, context):
    """Engine settings are read by view_draw: redraw the 3D views so they apply at once."""
    try:
        for win in context.window_manager.windows:
            for area in win.screen.areas:
                if area.type == "VIEW_3D":
                    area.tag_redraw()
    except Exception:  # no window (background mode)
        pass


def _repaint_annual(context):
    from .annual import paint

    paint(context.scene)
    _redraw_viewports(None, context)


class LuxmapSceneSettings(bpy.types.PropertyGroup):
    # annual daylight (addon/blender/annual.py, core/annual/)
    annual_weather: StringProperty(
        name="Weather File",
        subtype="FILE_PATH",
        description="EPW (or TMY3 CSV) weather file of the site: its hourly direct and diffuse "
        "irradiance make the year's Perez skies",
    )
    annual_occupancy: EnumProperty(
        name="Occupancy",
        items=[
            ("DEFAULT", "8–18 h, Every Day", "LM-83's 3650 occupied hours (local standard time)"),
            ("WEEKDAYS", "8–18 h, Weekdays", "Monday to Friday only"),
        ],
        default="DEFAULT",
    )
    annual_paths: IntProperty(
        name="Paths per Point",
        default=128,
        min=8,
        description="Random-walk paths per point and randomisation of the "
        "daylight coefficients: more for smaller error bars",
    )
    annual_show: EnumProperty(
        name="Show",
        items=[(k, m[3], m[2]) for k, m in ANNUAL_METRICS.items()],
        default="DA",
        description="The annual metric the calculation surfaces show in false colour "
        "(Solid shading › Color: Attribute)",
        update=lambda self, context: _repaint_annual(context),
    )
    annual_da_lx: FloatProperty(
        name="DA Threshold (lx)",
        default=300.0,
        min=1.0,
        description="Daylight autonomy threshold; sDA counts the points "
        "above it for half the occupied hours",
    )
    sampler: EnumProperty(
        name="Sampler",
        items=[
            ("SOBOL", "Sobol (QMC)", "Scrambled Sobol quasi-Monte Carlo sequence"),
            ("RANDOM", "Pseudo-random", "Plain Monte Carlo, for comparison"),
        ],
        default="SOBOL",
    )
    photons: IntProperty(
        name="Photons",
        default=1 << 20,
        min=1,
        soft_min=1024,
        description="Photons traced from the lights (the forward pass)",
    )
    use_target_error: BoolProperty(
        name="Target Error",
        default=False,
        description="Trace photons until the estimated error of the sensors falls under the "
        "target (photons is then the upper limit)",
    )
    target_error: FloatProperty(
        name="Target",
        default=2.0,
        min=0.01,
        max=100.0,
        subtype="PERCENTAGE",
        description="Relative standard error, %",
    )
    use_time_limit: BoolProperty(
        name="Time Budget",
        default=False,
        description="A progressive bake: a first complete result within seconds, shown at "
        "once, then rounds that refine it while the time lasts (Esc keeps the last round)",
    )
    time_limit: FloatProperty(
        name="Seconds",
        default=30.0,
        min=1.0,
        soft_max=3600.0,
        description="The time budget of a progressive bake, seconds (with a target error: "
        "whichever comes first)",
    )
    seed: IntProperty(name="Seed", default=0, min=0)
    scrambles: IntProperty(
        name="Scrambles",
        default=8,
        min=2,
        max=64,
        description="Independent randomisations (for the error estimate)",
    )
    gather_rays: IntProperty(
        name="Sensor Rays",
        default=1024,
        min=1,
        description="Gather rays per sensor point (the backward pass)",
    )
    maintenance_factor: FloatProperty(
        name="Maintenance Factor",
        default=0.8,
        min=0.01,
        max=1.0,
        description="MF of EN 12464-1 / CIE 97 (LLMF·LSF·LMF·RSMF): maintained Ē_m = MF × the "
        "computed (new) illuminance, checked against the activity",
    )
    use_world_sky: BoolProperty(
        name="Sky from World",
        default=False,
        description="Light the scene with the World background as a sky: its colour × "
        "strength, or its Environment Texture, at 683 lm/W (1 W/m²/sr = 683 cd/m²)",
    )
    side: EnumProperty(
        name="Side",
        items=[
            (
                "LIT",
                "Lit Side",
                "The side facing the space the lights reach, whatever the face's winding "
                "(closed solids and rooms); the front on open surfaces",
            ),
            ("FRONT", "Front", "The side the face normal points to"),
            ("MAX", "Max of Both", "The larger value of the two sides of each face"),
        ],
        default="LIT",
        description="Which side of a two-sided face is written (next bake)",
    )
    quantity: EnumProperty(
        name="Show",
        items=[
            ("ILLUMINANCE", "Illuminance (lx)", "Illuminance E in lux"),
            ("LUMINANCE", "Luminance (cd/m²)", "Luminance L in cd/m²"),
            (
                "DAYLIGHT_FACTOR",
                "Daylight Factor (%)",
                "DF = E / E_h,unobstructed under the CIE overcast sky (Scene › Luxmap Sky), in %",
            ),
        ],
        default="ILLUMINANCE",
        update=_recolor,
    )
    scale: EnumProperty(
        name="Scale",
        items=[("LOG", "Log", "Logarithmic scale"), ("LINEAR", "Linear", "Linear scale")],
        default="LOG",
        update=_recolor,
    )
    cmap: EnumProperty(
        name="Colours",
        items=[
            ("viridis", "Viridis", "Perceptually uniform"),
            ("turbo", "Turbo", "Rainbow-like, high contrast"),
        ],
        default="viridis",
        update=_recolor,
    )
    auto_range: BoolProperty(
        name="Auto Range",
        default=True,
        update=_recolor,
        description="Range from the 1st to 99th percentile, rounded",
    )
    range_min: FloatProperty(name="Min", default=10.0, min=0.0, update=_recolor)
    range_max: FloatProperty(name="Max", default=1000.0, min=0.0, update=_recolor)
    csv_path: StringProperty(name="CSV", subtype="FILE_PATH", default="//luxmap_surfaces.csv")

    # The Luxmap render engine (viewport Rendered shading and F12); the false-colour scale
    # above (scale, colours, range) is shared with it.
    engine_display: EnumProperty(
        name="Display",
        items=[
            (
                "LUMINANCE",
                "Luminance (cd/m²)",
                "Grey image of the luminance, exposed so that "
                "the key luminance is 18 % grey; Blender's colour management applies",
            ),
            (
                "FALSE_COLOR",
                "False Colour Luminance",
                "Luminance in cd/m² on the false-colour scale, with a legend",
            ),
            (
                "ILLUMINANCE",
                "False Colour Illuminance",
                "Illuminance in lx on the surfaces seen, on the false-colour scale, with a legend",
            ),
        ],
        default="LUMINANCE",
        update=_redraw_viewports,
    )
    engine_auto_exposure: BoolProperty(
        name="Auto Exposure",
        default=True,
        update=_redraw_viewports,
        description="Show the image's geometric-mean luminance as 18 % grey",
    )
    engine_key_cdm2: FloatProperty(
        name="Key Luminance",
        default=50.0,
        min=1e-6,
        soft_max=1e4,
        update=_redraw_viewports,
        description="Luminance (cd/m²) shown as 18 % grey when Auto Exposure is off",
    )
    engine_variant: EnumProperty(
        name="Method",
        items=[
            (
                "GATHER",
                "Map + Gather",
                "One QMC gather bounce at the first diffuse hit reads the map: accurate",
            ),
            (
                "MAP",
                "Map Only",
                "Analytic direct light + the map's secondary light: fast, "
                "coarse where indirect light varies quickly",
            ),
        ],
        default="GATHER",
        update=_redraw_viewports,
    )
    engine_target_error: FloatProperty(
        name="Pixel Error",
        default=2.0,
        min=0.1,
        max=50.0,
        subtype="PERCENTAGE",
        update=_redraw_viewports,
        description="Refine each pixel until its estimated relative standard error is below this",
    )
    engine_max_spp: IntProperty(
        name="Max Samples",
        default=256,
        min=8,
        soft_max=4096,
        update=_redraw_viewports,
        description="Samples per pixel at most",
    )
    engine_pixel_size: IntProperty(
        name="Viewport Pixel Size",
        default=1,
        min=1,
        max=8,
        update=_redraw_viewports,
        description="Render the viewport at 1/n of its resolution",
    )
    engine_legend: BoolProperty(
        name="Legend in Image",
        default=True,
        update=_redraw_viewports,
        description="Draw the false-colour legend (colour bar, values, unit) into the F12 "
        "Combined image; the photometric passes stay untouched",
    )
    engine_iso_lines: BoolProperty(
        name="Iso-Lines",
        default=False,
        update=_redraw_viewports,
        description="Draw contour lines where the shown quantity crosses the levels "
        "(iso-luminance or iso-lux), from the per-pixel values' sub-pixel crossings; "
        "bakes also write them onto the baked surfaces and calculation grids as "
        "edge meshes (LX Iso …, iso-lux or iso-DF per Show)",
    )
    engine_iso_levels: StringProperty(
        name="Levels",
        default="",
        update=_redraw_viewports,
        description="Iso-line levels in the shown unit (cd/m², lx, or % for the daylight "
        'factor), e.g. "100 300 500"; empty: the legend\'s tick values',
    )
    # the refined map saved beside the .blend (addon/bpyfree/sidecar.py), relative to the file
    bake_sidecar: StringProperty(
        name="Bake File",
        default="",
        subtype="FILE_PATH",
        options={"PATH_SUPPORTS_BLEND_RELATIVE"},
        description="Where the engine's last bake was saved with this file (written on save, "
        "reused after reopening while the scene is unchanged)",
    )
    # the light groups' bakes saved beside the .blend (addon/bpyfree/sidecar.py), relative
    group_bake_sidecar: StringProperty(
        name="Group Bake File",
        default="",
        subtype="FILE_PATH",
        options={"PATH_SUPPORTS_BLEND_RELATIVE"},
        description="Where Bake Illumination's light-group bakes were saved with this file "
        "(written on save; after reopening, light scenes switch from them without tracing "
        "while the scene is unchanged)",
    )


class LuxmapSurfaceStats(bpy.types.PropertyGroup):
    # name (inherited) is the calculation surface object's name
    e_avg: FloatProperty(name="Eavg")
    e_min: FloatProperty(name="Emin")
    e_max: FloatProperty(name="Emax")
    u0: FloatProperty(name="U0")
    ud: FloatProperty(name="Ud")
    stderr_avg: FloatProperty(name="Standard Error")
    stderr_min: FloatProperty(name="Standard Error of Emin", default=float("nan"))
    stderr_u0: FloatProperty(name="Standard Error of U0", default=float("nan"))
    points_left_out: IntProperty(
        name="Points Left Out",
        description="Points that see no room (inside furniture or walls, "
        "buried, outside the model): not in Eavg, Emin, U0",
    )
    left_out_positions: StringProperty(name="Positions Left Out (m)")
    sensors: IntProperty(name="Sensors")
    area: FloatProperty(name="Area")
    df_avg: FloatProperty(name="DF mean (%)", default=float("nan"))
    df_min: FloatProperty(name="DF min (%)", default=float("nan"))


class LuxmapLegendEntry(bpy.types.PropertyGroup):
    value: FloatProperty()
    label: StringProperty()
    color: FloatVectorProperty(subtype="COLOR", size=3, min=0.0, max=1.0)


class LuxmapMessage(bpy.types.PropertyGroup):
    text: StringProperty()


class LuxmapResult(bpy.types.PropertyGroup):
    has_result: BoolProperty(default=False)
    when: StringProperty()
    version: StringProperty()
    sampler: StringProperty()
    photons: IntProperty()
    seed: IntProperty()
    side: StringProperty()
    triangles: IntProperty()
    sensors: IntProperty()
    lights: IntProperty()
    export_s: FloatProperty()
    simulate_s: FloatProperty()
    writeback_s: FloatProperty()
    vmin: FloatProperty()
    vmax: FloatProperty()
    unit: StringProperty()
    scale: StringProperty()
    cmap: StringProperty()
    surfaces: CollectionProperty(type=LuxmapSurfaceStats)
    legend: CollectionProperty(type=LuxmapLegendEntry)
    messages: CollectionProperty(type=LuxmapMessage)
    generated: CollectionProperty(type=LuxmapMessage)
    glare: CollectionProperty(type=LuxmapMessage)  # the last report's UGR lines
    annual: CollectionProperty(type=LuxmapMessage)  # the last annual run's summary
    annual_legend: CollectionProperty(type=LuxmapLegendEntry)  # its false colour's legend
    annual_legend_title: StringProperty()


def activity_items():
    """EnumProperty items of the EN 12464-1 activity table (core/design/activities.py)."""
    from ...core.design.activities import ACTIVITIES

    return [
        (k, a.title, f"Ē_m {a.em_lx:.0f} lx, U0 {a.u0:.2f}, UGR_L {a.ugr_l:g}, Ra {a.ra}")
        for k, a in ACTIVITIES.items()
    ]


#: built once: Blender keeps the strings of static enum items alive
ACTIVITY_ITEMS = activity_items()


class LuxmapObjectSettings(bpy.types.PropertyGroup):
    calc_surface: BoolProperty(
        name="Calculation Surface",
        default=False,
        description="Measure illuminance at this mesh's face centres, facing its face normals. "
        "The mesh is a virtual lux meter grid: it blocks no light",
    )
    sensor_offset: FloatProperty(
        name="Offset",
        default=0.0,
        subtype="DISTANCE",
        unit="LENGTH",
        description="Move the sensor points along the face normals",
    )
    light_group: StringProperty(
        name="Light Group",
        default="",
        description="The luminaires that switch and dim together (Light Scenes): a lamp, or a "
        "mesh's emissive faces. Empty: the group 'other'. With any group set, Bake "
        "Illumination bakes each group on its own, and light scenes recombine them",
    )
    is_portal: BoolProperty(
        name="Portal",
        default=False,
        description="This mesh closes an opening (a window's hole or its pane) between a room "
        "and the sky: Luxmap samples sky light through it, for gathers and photons. "
        "It blocks no light and is not lit itself",
    )
    is_result: BoolProperty(
        default=False,
        options={"HIDDEN"},
        description="Made by Luxmap to hold results; never exported",
    )
    # EN 12464-1 checks of a calculation surface (core/design): what it is and what it needs
    area_kind: EnumProperty(
        name="Area",
        default="NONE",
        items=[
            ("NONE", "Not Checked", "A plain lux meter grid"),
            ("TASK", "Task Area", "EN 12464-1 task area: the activity's Ē_m and U0"),
            (
                "SURROUNDING",
                "Immediate Surrounding",
                "The 0.5 m band round a task area: "
                "Ē_m from the task's (EN 12464-1 Table 1), U0 ≥ 0.40",
            ),
            (
                "BACKGROUND",
                "Background",
                "The 3 m band or the rest of the room: ⅓ of the surrounding's Ē_m, U0 ≥ 0.10",
            ),
            (
                "ROOM",
                "Room Working Plane",
                "The whole room less its wall band: the activity's Ē_m, U0",
            ),
        ],
    )
    activity: EnumProperty(
        name="Activity",
        items=ACTIVITY_ITEMS,
        default="office.writing",
        description="EN 12464-1 activity whose requirements apply",
    )
    glare_observer: BoolProperty(
        name="Glare Observer",
        default=False,
        description="Rate discomfort glare (CIE 117 UGR) here in the report: the eye at the "
        "object's origin, looking along its −Z (a camera's view); the limit is its "
        "activity's UGR_L",
    )
    workplane_m: FloatProperty(
        name="Workplane Height",
        default=0.8,
        min=0.0,
        subtype="DISTANCE",
        unit="LENGTH",
        description="Height of the grid above the faces it was placed on",
    )
    result_source: StringProperty(options={"HIDDEN"})


class LuxmapMaterialSettings(bpy.types.PropertyGroup):
    override: BoolProperty(
        name="Measured Values",
        default=False,
        description="Use the reflectances typed here instead of the shader's",
    )
    diffuse: FloatProperty(
        name="Diffuse",
        default=0.5,
        min=0.0,
        max=1.0,
        subtype="FACTOR",
        description="Diffuse (Lambertian) luminous reflectance",
    )
    specular: FloatProperty(
        name="Mirror",
        default=0.0,
        min=0.0,
        max=1.0,
        subtype="FACTOR",
        description="Specular (ideal mirror) reflectance",
    )
    transmission: FloatProperty(
        name="Transmission",
        default=0.0,
        min=0.0,
        max=1.0,
        subtype="FACTOR",
        description="Clear glass weight (Fresnel applied)",
    )
    ior: FloatProperty(name="IOR", default=1.5, min=1.0, max=4.0)
    emission_mode: EnumProperty(
        name="Emission",
        items=[
            (
                "SHADER",
                "From Shader",
                "The shader's Emission (Emission shader or Principled "
                "BSDF) makes the faces an area light: 683 lm/W × strength × colour luminance, cd/m²",
            ),
            (
                "LUMINANCE",
                "Luminance (cd/m²)",
                "The faces are an area light of the luminance "
                "typed here (overrides the shader's strength)",
            ),
            ("OFF", "Not a Light", "The faces emit nothing in Luxmap"),
        ],
        default="SHADER",
    )
    luminance_cdm2: FloatProperty(
        name="Luxmap luminance (cd/m²)",
        default=1000.0,
        min=0.0,
        soft_max=1e5,
        description="Luminance of the faces, cd/m² (uniform, Lambertian)",
    )


# '//' (relative to the .blend) paths must be declared from Blender 5 on; 4.2 has no flag
_PATH_OPTIONS = (
    {"PATH_SUPPORTS_BLEND_RELATIVE"}
    if "is_path_supports_blend_relative" in bpy.types.Property.bl_rna.properties
    else set()
)


class LuxmapLightSettings(bpy.types.PropertyGroup):
    mode: EnumProperty(
        name="Intensity",
        items=[
            ("WATTS", "Blender Power", "Convert Blender's watts with 683 lm/W"),
            ("CANDELA", "Intensity (cd)", "Luminous intensity in candela (on the axis for a spot)"),
            ("LUMEN", "Flux (lm)", "Luminous flux in lumen"),
            (
                "FILE",
                "Photometric File",
                "The luminaire maker's intensity distribution: an "
                "IES (.ies) or EULUMDAT (.ldt) file; for a spot it replaces the cone",
            ),
        ],
        default="WATTS",
    )
    intensity_cd: FloatProperty(
        name="Intensity",
        default=1000.0,
        min=0.0,
        soft_max=1e6,
        description="Luminous intensity, cd",
    )
    flux_lm: FloatProperty(
        name="Flux", default=1000.0, min=0.0, soft_max=1e6, description="Luminous flux, lm"
    )
    photometric_file: StringProperty(
        name="Photometric File",
        subtype="FILE_PATH",
        default="",
        options=_PATH_OPTIONS,
        description="IES (LM-63) or EULUMDAT (.ldt) file; nadir along the light's -Z, C0 along "
        "its local X",
    )
    photometric_multiplier: FloatProperty(
        name="Multiplier",
        default=1.0,
        min=0.0,
        soft_max=10.0,
        description="Scales the file's intensities (dimming, maintenance factor, lamp count)",
    )


class LuxmapSkySettings(bpy.types.PropertyGroup):
    """Scene › Luxmap Sky: a standard sky (core/sky/standard.py); the World sky stays separate."""

    model: EnumProperty(
        name="Sky",
        default="NONE",
        items=[
            ("NONE", "None", "No standard sky (the World sky may still be used)"),
            ("CIE", "CIE Sky", "A CIE general sky (ISO 15469) or the CIE overcast sky"),
            (
                "PEREZ",
                "Perez All-Weather",
                "Perez 1993 from direct-normal and diffuse-horizontal irradiance",
            ),
        ],
    )
    cie_type: EnumProperty(name="Type", default="OVERCAST", items=CIE_ITEMS)
    normalisation: EnumProperty(
        name="Normalisation",
        default="DIFFUSE",
        items=[
            (
                "DIFFUSE",
                "Diffuse Horizontal (lx)",
                "The sky's illuminance on an unobstructed horizontal plane",
            ),
            ("ZENITH", "Zenith Luminance (cd/m²)", "The luminance of the sky at the zenith"),
        ],
    )
    diffuse_horizontal_lx: FloatProperty(name="E_dh (lx)", default=10000.0, min=1e-3, soft_max=1e5)
    zenith_luminance_cdm2: FloatProperty(name="Lz (cd/m²)", default=4000.0, min=1e-3, soft_max=1e5)
    direct_normal_lx: FloatProperty(
        name="Sun (lx)",
        default=70000.0,
        min=0.0,
        soft_max=130000.0,
        description="The sun's direct normal illuminance",
    )
    direct_normal_wm2: FloatProperty(
        name="Direct Normal (W/m²)", default=600.0, min=0.0, max=1367.0
    )
    diffuse_horizontal_wm2: FloatProperty(
        name="Diffuse Horizontal (W/m²)", default=120.0, min=0.01, max=1000.0
    )
    sun_as: EnumProperty(
        name="Sun",
        default="NONE",
        items=[
            ("NONE", "None", "No sun (overcast)"),
            ("PARALLEL", "Parallel Light", "An analytic sun with sharp shadows"),
            ("DISC", "Disc in the Sky", "A 0.27° disc in the sky's radiance (noisy at sensors)"),
        ],
    )
    sun_source: EnumProperty(
        name="Sun Position",
        default="LOCATION",
        items=[
            (
                "SUN_POSITION",
                "Sun Position Add-on",
                "Location, date and time of Blender's Sun Position add-on",
            ),
            (
                "LOCATION",
                "Location and Time",
                "Latitude, longitude, date, time and time zone below (NREL SPA)",
            ),
            ("ANGLES", "Angles", "Altitude and azimuth (from north towards east)"),
        ],
    )
    latitude: FloatProperty(
        name="Latitude", default=48.85, min=-90.0, max=90.0, description="North positive, °"
    )
    longitude: FloatProperty(
        name="Longitude", default=2.35, min=-180.0, max=180.0, description="East positive, °"
    )
    year: IntProperty(name="Year", default=2026, min=1, max=9999)
    month: IntProperty(name="Month", default=6, min=1, max=12)
    day: IntProperty(name="Day", default=21, min=1, max=31)
    time_h: FloatProperty(
        name="Time (h)", default=12.0, min=0.0, max=23.999, description="Local clock time, hours"
    )
    utc_offset_h: FloatProperty(
        name="UTC Offset (h)",
        default=2.0,
        min=-14.0,
        max=14.0,
        description="Time zone incl. daylight saving (Paris in summer: +2)",
    )
    sun_altitude: FloatProperty(
        name="Altitude",
        default=math.radians(45.0),
        subtype="ANGLE",
        min=-math.pi / 2,
        max=math.pi / 2,
    )
    sun_azimuth: FloatProperty(
        name="Azimuth",
        default=math.radians(180.0),
        subtype="ANGLE",
        description="From north towards east (180° = south)",
    )
    north_offset: FloatProperty(
        name="North Offset",
        default=0.0,
        subtype="ANGLE",
        description="North turned from +Y towards +X (as the Sun Position add-on)",
    )
    ground: EnumProperty(
        name="Ground",
        default="CIE",
        items=[
            ("CIE", "CIE Ground", "Below the horizon a uniform luminance ρ·E_h/π"),
            ("NONE", "Black", "Nothing below the horizon: the scene models its real ground"),
        ],
    )
    ground_reflectance: FloatProperty(
        name="Ground Reflectance", default=0.2, min=0.0, max=1.0, subtype="FACTOR"
    )


CLASSES = (
    LuxmapSkySettings,
    LuxmapSceneSettings,
    LuxmapSurfaceStats,
    LuxmapLegendEntry,
    LuxmapMessage,
    LuxmapResult,
    LuxmapObjectSettings,
    LuxmapMaterialSettings,
    LuxmapLightSettings,
)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Scene.luxmap = PointerProperty(type=LuxmapSceneSettings)
    bpy.types.Scene.luxmap_sky = PointerProperty(type=LuxmapSkySettings)
    bpy.types.Scene.luxmap_result = PointerProperty(type=LuxmapResult)
    bpy.types.Object.luxmap = PointerProperty(type=LuxmapObjectSettings)
    bpy.types.Material.luxmap = PointerProperty(type=LuxmapMaterialSettings)
    bpy.types.Light.luxmap = PointerProperty(type=LuxmapLightSettings)


def unregister():
    for owner, attr in (
        (bpy.types.Light, "luxmap"),
        (bpy.types.Material, "luxmap"),
        (bpy.types.Object, "luxmap"),
        (bpy.types.Scene, "luxmap_result"),
        (bpy.types.Scene, "luxmap_sky"),
        (bpy.types.Scene, "luxmap"),
    ):
        try:
            delattr(owner, attr)
        except AttributeError:
            pass
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
