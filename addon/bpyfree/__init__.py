"""The add-on's parts that need no Blender: unit conventions, face ids, the user's error,
the bake sidecar and the render engine's bpy-free parts (engine/). Nothing here imports
bpy, gpu, blf or mathutils, not even inside a function (tests/test_layout.py checks it), so
all of it imports and is tested without Blender; it imports the core and itself only.
"""
