"""The light kinds a scene file names, by their "type": `LIGHT_TYPES` maps each to its
class (one module per kind in this package), whose `scene_fields` say which fields it takes
and whose `from_dict` builds it. The scene reader (io/scene_file.py) checks a light's fields
against these and adds the kinds read from photometric files ("ies", "ldt").
"""

from __future__ import annotations

from .area import AreaLight
from .cosine import CosineLight
from .point import PointLight
from .spot import SpotLight
from .sun import SunLight
from .tabulated import TabulatedLight

#: scene-file "type" → light class, in the order error messages list them
LIGHT_TYPES = {
    cls.kind: cls
    for cls in (PointLight, SpotLight, TabulatedLight, CosineLight, SunLight, AreaLight)
}
