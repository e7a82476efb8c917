"""Blender materials → Luxmap materials (luminous reflectance parts), with notes for the UI.

The shader graph is read, not evaluated: the node plugged into the active Material Output's
Surface is converted when it is a Principled, Diffuse, Glossy, Glass, Refraction or
Transparent BSDF, or a Mix/Add Shader of those; textures and other nodes fall back to the
material's Viewport Display colour, with a note. A material's override (Material ›
Luxmap › Measured Values) replaces all of that by the values the user types.

Emission (`emission_info`): an Emission shader, or a Principled BSDF's Emission Color ×
Emission Strength, inside Mix/Add Shaders with their weights, makes the faces an area light
(export.py) of luminance 683 lm/W × strength × the colour's luminance Y, cd/m²
(`lights.emission_luminance_cdm2`: Cycles renders strength S as radiance S W/(m²·sr)).
Material › Luxmap › Emission can type a luminance instead, or switch the light off. An
emission whose strength or colour comes from a texture or node is not a light (one
`EmissionInfo.ignored` reason, noted once per object by export).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..bpyfree import convert
from . import lights as lightconv

DEFAULT_DIFFUSE = 0.8  # Blender renders objects without a material as 0.8 grey
MAX_DEPTH = 8


@dataclass
class EmissionInfo:
    """What a material emits as an area light: `luminance_cdm2` (0: not a light), how it
    was obtained (`source`, for the UI and report), why an emission Blender renders is not
    used (`ignored`, else ""), and the sides that emit ("BOTH" as Cycles renders an
    emissive face; "FRONT" or "BACK" when the material's Emission Sampling says so)."""

    luminance_cdm2: float = 0.0
    source: str = ""
    ignored: str = ""
    sides: str = "BOTH"


@dataclass
class MaterialInfo:
    name: str
    diffuse: float
    specular: float
    transmission: float
    ior: float
    source: str  # "measured values", "Principled BSDF", …
    notes: list = field(default_factory=list)
    rgb: tuple | None = None
    thin: bool = False  # glass on an open mesh: a one-face pane
    glossy: float = 0.0  # GGX lobe weight and its roughness
    roughness: float = 0.5
    emission: EmissionInfo = field(default_factory=EmissionInfo)

    def parts(self) -> dict:
        return {
            "diffuse": self.diffuse,
            "specular": self.specular,
            "transmission": self.transmission,
            "ior": self.ior,
        }

    def to_dict(self) -> dict:
        return {
            "diffuse": self.diffuse,
            "specular": self.specular,
            "transmission": self.transmission,
            "ior": self.ior,
            "source": self.source,
            "notes": list(self.notes),
        }


def _value(node, name, notes, default=None):
    sock = node.inputs.get(name)
    if sock is None:
        return default
    if sock.is_linked:
        notes.append(f"{node.name}: '{name}' is driven by a node link; using its unlinked value")
    v = sock.default_value
    try:
        return tuple(v)
    except TypeError:
        return float(v)


def _colour(node, name, mat, notes):
    sock = node.inputs.get(name)
    if sock is None:
        return (1.0, 1.0, 1.0)
    if sock.is_linked:
        rgb = tuple(mat.diffuse_color)[:3] if mat is not None else (DEFAULT_DIFFUSE,) * 3
        missing = _missing_image(_follow(sock))
        if missing is not None:
            notes.append(
                f"{node.name}: the image texture {missing[0]!r} for '{name}' is missing "
                f"({missing[1]}); used the Viewport Display colour instead, reflectance "
                f"{convert.luminance_y(rgb):.2f}"
            )
        else:
            notes.append(
                f"{node.name}: '{name}' comes from a texture or node; using the material's "
                "Viewport Display colour (set Measured Values for a measured reflectance)"
            )
        return rgb
    return tuple(sock.default_value)[:3]


def _missing_image(node):
    """(image name, path) when `node` is an Image Texture whose file does not exist and is
    not packed into the .blend; else None."""
    if node is None or node.bl_idname != "ShaderNodeTexImage" or node.image is None:
        return None
    img = node.image
    if img.packed_file is not None or img.source not in ("FILE", "SEQUENCE", "TILED"):
        return None
    import os

    import bpy

    path = bpy.path.abspath(img.filepath, library=img.library)
    if img.source == "TILED" or "<UDIM>" in path:
        return None  # tiles are files per tile: not checked here
    if os.path.exists(path):
        return None
    return img.name, img.filepath or "no file path"


def _emits(node, colour_input: str, strength_input: str | None) -> bool:
    """True when an emission has a non-zero strength and a colour that is not black (or is
    linked to a texture). Files from Blender 2.8–3.x carry Emission Strength 1 with a black
    colour on every material: that emits nothing and is not worth a note."""
    strength = 1.0
    if strength_input is not None:
        sock = node.inputs.get(strength_input)
        if sock is None:
            return False
        if not sock.is_linked:
            strength = float(sock.default_value)
    if strength == 0.0:
        return False
    col = node.inputs.get(colour_input)
    if col is None:
        return False
    return col.is_linked or max(tuple(col.default_value)[:3]) > 0.0


def _follow(sock):
    """The node feeding an input socket, skipping reroutes; None when unlinked."""
    if not sock.is_linked:
        return None
    node = sock.links[0].from_node
    seen = 0
    while node.bl_idname == "NodeReroute" and seen < 64:
        if not node.inputs[0].is_linked:
            return None
        node = node.inputs[0].links[0].from_node
        seen += 1
    return node


def _shader(node, mat, notes, depth=0):
    """(parts, source, rgb) for a shader node."""
    kind = node.bl_idname
    if depth > MAX_DEPTH:
        notes.append("shader graph too deep; using the Viewport Display colour")
        return convert.diffuse_parts(mat.diffuse_color), "viewport colour", None
    if kind == "ShaderNodeBsdfPrincipled":
        rgb = _colour(node, "Base Color", mat, notes)
        parts, more = convert.principled_parts(
            rgb,
            _value(node, "Metallic", notes, 0.0),
            _value(node, "Roughness", notes, 0.5),
            _value(node, "Transmission Weight", notes, 0.0),
            _value(node, "IOR", notes, 1.5),
        )
        notes.extend(more)
        alpha = _value(node, "Alpha", [], 1.0)
        if alpha is not None and alpha < 1.0:
            notes.append(f"Alpha {alpha:.2f} < 1 ignored (the surface is opaque in Luxmap)")
        for extra in ("Coat Weight", "Sheen Weight", "Subsurface Weight"):
            v = _value(node, extra, [], 0.0)
            if v:
                notes.append(f"'{extra}' {v:.2f} not modelled")
        return parts, "Principled BSDF", rgb
    if kind == "ShaderNodeBsdfDiffuse":
        rgb = _colour(node, "Color", mat, notes)
        return convert.diffuse_parts(rgb), "Diffuse BSDF", rgb
    if kind in ("ShaderNodeBsdfGlossy", "ShaderNodeBsdfAnisotropic"):
        rgb = _colour(node, "Color", mat, notes)
        rough = _value(node, "Roughness", notes, 0.5)
        y = min(max(convert.luminance_y(rgb), 0.0), 1.0)
        if rough < convert.ROUGHNESS_MIRROR_MAX:
            parts = {"diffuse": 0.0, "specular": y, "transmission": 0.0, "ior": 1.5}
        else:
            notes.append(
                f"Glossy BSDF with roughness {rough:.2f} ≥ "
                f"{convert.ROUGHNESS_MIRROR_MAX}: a GGX glossy lobe"
            )
            parts = {
                "diffuse": 0.0,
                "specular": 0.0,
                "transmission": 0.0,
                "ior": 1.5,
                "glossy": y,
                "roughness": min(max(float(rough), 0.01), 1.0),
            }
        return parts, "Glossy BSDF", rgb
    if kind in ("ShaderNodeBsdfGlass", "ShaderNodeBsdfRefraction"):
        rgb = _colour(node, "Color", mat, notes)
        rough = _value(node, "Roughness", notes, 0.0)
        if rough >= convert.ROUGHNESS_MIRROR_MAX:
            notes.append("rough glass treated as clear glass")
        y = min(max(convert.luminance_y(rgb), 0.0), 1.0)
        ior = max(float(_value(node, "IOR", notes, 1.5)), 1.0)
        if kind == "ShaderNodeBsdfRefraction":
            notes.append("Refraction BSDF treated as glass (with Fresnel reflection)")
        return ({"diffuse": 0.0, "specular": 0.0, "transmission": y, "ior": ior}, "Glass BSDF", rgb)
    if kind == "ShaderNodeBsdfTransparent":
        rgb = _colour(node, "Color", mat, notes)
        y = min(max(convert.luminance_y(rgb), 0.0), 1.0)
        return (
            {"diffuse": 0.0, "specular": 0.0, "transmission": y, "ior": 1.0},
            "Transparent BSDF",
            rgb,
        )
    if kind in ("ShaderNodeMixShader", "ShaderNodeAddShader"):
        if kind == "ShaderNodeMixShader":
            fac_sock, a_sock, b_sock = node.inputs[0], node.inputs[1], node.inputs[2]
            if fac_sock.is_linked:
                notes.append(f"{node.name}: Fac is driven by a node link; using 0.5")
                fac = 0.5
            else:
                fac = float(fac_sock.default_value)
        else:
            a_sock, b_sock = node.inputs[0], node.inputs[1]
            fac = None
        sides = []
        for sock in (a_sock, b_sock):
            n = _follow(sock)
            if n is None:
                sides.append({"diffuse": 0.0, "specular": 0.0, "transmission": 0.0, "ior": 1.5})
            else:
                sides.append(_shader(n, mat, notes, depth + 1)[0])
        if fac is None:
            parts = {k: sides[0].get(k, 0.0) + sides[1].get(k, 0.0) for k in convert.PARTS}
            half = convert.mix_parts(sides[0], sides[1], 0.5)
            parts["ior"], parts["roughness"] = half["ior"], half["roughness"]
            parts = convert.clamp_sum(parts)
            notes.append("Add Shader: parts summed (clamped to 1)")
            return parts, "Add Shader", None
        return convert.mix_parts(sides[0], sides[1], fac), "Mix Shader", None
    if kind == "ShaderNodeEmission":  # reflects nothing; its light: emission_info
        return {"diffuse": 0.0, "specular": 0.0, "transmission": 0.0, "ior": 1.5}, "Emission", None
    if kind == "ShaderNodeBsdfTranslucent":
        rgb = _colour(node, "Color", mat, notes)
        notes.append("Translucent BSDF (diffuse transmission) not modelled; treated as diffuse")
        return convert.diffuse_parts(rgb), "Translucent BSDF", rgb
    notes.append(
        f"shader node '{node.name}' ({kind}) is not understood; using the material's "
        "Viewport Display colour"
    )
    return convert.diffuse_parts(mat.diffuse_color), "viewport colour", tuple(mat.diffuse_color)[:3]


def _emission_terms(node, weight, terms, reasons, depth=0):
    """Append (weight, strength, rgb) of each emission in the shader graph under `node`
    to `terms`, and to `reasons` why an emission cannot be read (a texture or node drives
    it). Mix Shaders weight their sides by (1 − Fac, Fac), Add Shaders by 1."""
    if node is None or depth > MAX_DEPTH or weight <= 0.0:
        return
    kind = node.bl_idname
    if kind in ("ShaderNodeEmission", "ShaderNodeBsdfPrincipled"):
        principled = kind == "ShaderNodeBsdfPrincipled"
        colour = (
            ("Emission Color" if node.inputs.get("Emission Color") is not None else "Emission")
            if principled
            else "Color"
        )
        strength = "Emission Strength" if principled else "Strength"
        if not _emits(node, colour, strength):
            return
        s_sock, c_sock = node.inputs[strength], node.inputs[colour]
        linked = [n for n, sk in ((strength, s_sock), (colour, c_sock)) if sk.is_linked]
        if linked:
            reasons.append(
                f"its {' and '.join(repr(n) for n in linked)} come(s) from a texture or node"
            )
            return
        terms.append((weight, float(s_sock.default_value), tuple(c_sock.default_value)[:3]))
    elif kind in ("ShaderNodeMixShader", "ShaderNodeAddShader"):
        if kind == "ShaderNodeMixShader":
            fac_sock, a, b = node.inputs[0], node.inputs[1], node.inputs[2]
            if fac_sock.is_linked:
                sub_terms: list = []
                for sock in (a, b):
                    _emission_terms(_follow(sock), 1.0, sub_terms, reasons, depth + 1)
                if sub_terms:
                    reasons.append(f"{node.name}: its Fac comes from a node")
                return
            fac = min(max(float(fac_sock.default_value), 0.0), 1.0)
            sides = ((a, 1.0 - fac), (b, fac))
        else:
            sides = ((node.inputs[0], 1.0), (node.inputs[1], 1.0))
        for sock, w in sides:
            _emission_terms(_follow(sock), weight * w, terms, reasons, depth + 1)


def _surface_node(mat):
    """The shader node plugged into the material's active output's Surface, or None."""
    tree = mat.node_tree
    if tree is None or (bpy_version() < (5, 0, 0) and not mat.use_nodes):
        return None
    out = _output_node(tree)
    surf = out.inputs.get("Surface") if out is not None else None
    return _follow(surf) if surf is not None else None


def emission_info(mat) -> EmissionInfo:
    """What the material (or None) emits as an area light (module docstring)."""
    if mat is None:
        return EmissionInfo()
    s = getattr(mat, "luxmap", None)
    mode = s.emission_mode if s is not None else "SHADER"
    cycles = getattr(mat, "cycles", None)  # Material › Settings › Emission Sampling
    sampling = getattr(cycles, "emission_sampling", "AUTO")
    sides = sampling if sampling in ("FRONT", "BACK") else "BOTH"
    if mode == "OFF":
        return EmissionInfo(0.0, "switched off (Material › Luxmap › Emission)")
    if mode == "LUMINANCE":
        return EmissionInfo(float(s.luminance_cdm2), "luminance set in cd/m²", "", sides)
    terms: list = []
    reasons: list = []
    _emission_terms(_surface_node(mat), 1.0, terms, reasons)
    L = sum(w * lightconv.emission_luminance_cdm2(strength, rgb) for w, strength, rgb in terms)
    if reasons:
        why = "; ".join(dict.fromkeys(reasons))
        return EmissionInfo(0.0, "", f"{why} (type a luminance in Material › Luxmap › Emission)")
    if not terms or L <= 0.0:
        return EmissionInfo()
    if len(terms) == 1 and terms[0][0] == 1.0:
        w, strength, rgb = terms[0]
        src = f"strength {strength:g} × 683 lm/W" + (
            ""
            if tuple(rgb) == (1.0, 1.0, 1.0)
            else f" × colour luminance {convert.luminance_y(rgb):.3f}"
        )
    else:
        src = f"{len(terms)} emissions × their Mix/Add weights × 683 lm/W"
    return EmissionInfo(float(L), src, "", sides)


def bpy_version() -> tuple:
    import bpy

    return tuple(bpy.app.version)


def _output_node(tree):
    outputs = [n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial"]
    for n in outputs:
        if n.is_active_output and n.target in ("ALL", "CYCLES"):
            return n
    for n in outputs:
        if n.target in ("ALL", "CYCLES"):
            return n
    return outputs[0] if outputs else None


def material_info(mat) -> MaterialInfo:
    """Convert one Blender material (or None: an object without material)."""
    if mat is None:
        return MaterialInfo(
            "(no material)",
            DEFAULT_DIFFUSE,
            0.0,
            0.0,
            1.5,
            "default grey",
            ["no material: Blender's default 0.8 grey"],
            (DEFAULT_DIFFUSE,) * 3,
        )
    name = mat.name
    s = getattr(mat, "luxmap", None)
    if s is not None and s.override:
        parts = convert.clamp_sum(
            {
                "diffuse": s.diffuse,
                "specular": s.specular,
                "transmission": s.transmission,
                "ior": max(s.ior, 1.0),
            }
        )
        notes = []
        if s.diffuse + s.specular + s.transmission > 1.0:
            notes.append("measured parts summed above 1 and were scaled to 1")
        return MaterialInfo(
            name,
            parts["diffuse"],
            parts["specular"],
            parts["transmission"],
            parts["ior"],
            "measured values",
            notes,
            emission=emission_info(mat),
        )
    notes: list[str] = []
    tree = mat.node_tree
    if bpy_version() < (5, 0, 0) and not mat.use_nodes:
        tree = None  # Blender < 5 renders such a material flat
    node = None
    if tree is not None:
        out = _output_node(tree)
        if out is not None:
            surf = out.inputs.get("Surface")
            node = _follow(surf) if surf is not None else None
    if node is None:
        notes.append(
            "no shader connected to the Material Output; using the Viewport Display colour"
        )
        parts, source, rgb = (
            convert.diffuse_parts(mat.diffuse_color),
            "viewport colour",
            tuple(mat.diffuse_color)[:3],
        )
    else:
        parts, source, rgb = _shader(node, mat, notes)
    return MaterialInfo(
        name,
        float(parts["diffuse"]),
        float(parts["specular"]),
        float(parts["transmission"]),
        float(parts["ior"]),
        source,
        notes,
        tuple(float(c) for c in rgb) if rgb is not None else None,
        glossy=float(parts.get("glossy", 0.0)),
        roughness=float(parts.get("roughness", 0.5)),
        emission=emission_info(mat),
    )
