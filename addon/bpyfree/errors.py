"""The add-on's one error for the user: what cannot be exported, baked or rendered, in one
sentence that says what to change. bpy-free, so that the parts of the add-on that need no
Blender (cameras, the bake cache, the viewport session) raise it too."""


class ExportError(Exception):
    """The scene cannot be baked; the message tells the user what to change."""
