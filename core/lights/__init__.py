"""Light sources: the abstract `Light` (base.py) and one module per kind, their registry by
scene-file type (registry.py), the light tree (tree.py), mirror images (mirror_images.py) and
the emitters that rays see (emission.py)."""
