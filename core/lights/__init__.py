"""Light sources: the abstract `Light` (base.py), one module per kind, their registry by scene-file type, the light tree, mirror images and emitters seen by rays."""
