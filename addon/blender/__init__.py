"""The add-on's Blender side: everything that reads or writes Blender data (export, bake,
write-back, the save handlers, the UI, the render engine). It imports bpyfree/ and the
core, never the other way round; nothing is imported at package level, so `register()`
decides when bpy is loaded.
"""

_cli_handle = None


def register(command=None):
    """Register the properties, operators, panels, the render engine and the save handlers,
    and `command` = (name, function), the `blender -c NAME` command, where Blender has
    command-line commands (4.2+)."""
    global _cli_handle
    import bpy

    from ...core.tracing.tracer import allow_allocator_tuning
    from . import annual, engine, light_scenes, operators, persist, properties, ui

    allow_allocator_tuning(one_arena=False)  # Blender's threads keep their own arenas

    properties.register()
    light_scenes.register()
    operators.register()
    annual.register()
    ui.register()
    engine.register()
    persist.register()
    if command is not None and _cli_handle is None and hasattr(bpy.utils, "register_cli_command"):
        _cli_handle = bpy.utils.register_cli_command(*command)


def unregister():
    global _cli_handle
    import bpy

    from . import annual, engine, light_scenes, operators, persist, properties, ui

    if _cli_handle is not None:
        bpy.utils.unregister_cli_command(_cli_handle)
        _cli_handle = None
    persist.unregister()
    engine.unregister()
    ui.unregister()
    annual.unregister()
    operators.unregister()
    light_scenes.unregister()
    properties.unregister()
