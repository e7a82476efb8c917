"""Luxmap as a Blender extension (id `luxmap`, module `bl_ext.<repo>.luxmap`).

This file is the extension entry: it imports nothing from bpy at module level, so the
repository can also be imported as a plain package (tests, the `python -m luxmap.addon.cli` entry).
`register()` wires the thin Blender adapter in `addon/`; the simulation itself is `core/`.
"""


def register():
    from .addon import register as _register

    _register()


def unregister():
    from .addon import unregister as _unregister

    _unregister()
