"""File formats in one place: scene files (scene_file.py), photometric files (photometry.py:
IES, EULUMDAT), EXR and PNG images (images.py), and JSON output (files.py)."""
