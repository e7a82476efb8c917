"""The render engine's bpy-free parts (the engine itself: addon/blender/engine/):

cache.py          the bake cache: a scene's fingerprint, the last two bakes, the
                  interruptible renderer over a bake
cameras.py        Blender camera → core Camera, the viewport's ViewCamera, the render
                  border
settings.py       Scene › Luxmap → RenderSettings, the viewport's refinement stages
display.py        luminance / illuminance → what is shown: exposure, false colour,
                  legend
session.py        the viewport session: the worker thread that bakes and refines, and
                  keeps the bake when only the view moves
passes.py         the F12 passes and how a round fills them
"""
