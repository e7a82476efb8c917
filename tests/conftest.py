"""The suite's tiers. Two markers (registered in pyproject.toml):

bpy    needs Blender's bpy module: every test under tests/addon/blender/ (marked here; not
       even collected where bpy is not installed) and the few elsewhere marked by hand (skipped)
slow   one of the tests that take the most time (whole bakes to a tight error, cluster
       runs, the extension build); marked by hand where they are defined

pytest -m "not slow and not bpy"      the fast tier, about a minute
pytest                                everything (what CI runs)
"""

import importlib.util
import os

import pytest

BLENDER_TESTS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "addon", "blender")
HAVE_BPY = importlib.util.find_spec("bpy") is not None
# without bpy the Blender tests are not even imported: their shared set-up
# (tests/fixtures/addon_session.py) imports bpy at module level
collect_ignore_glob = [] if HAVE_BPY else ["addon/blender/*"]


def pytest_collection_modifyitems(config, items):
    skip = pytest.mark.skip(reason="needs the bpy module (pip install bpy; Python 3.11 only)")
    for item in items:
        if str(item.path).startswith(BLENDER_TESTS + os.sep):
            item.add_marker(pytest.mark.bpy)
        if not HAVE_BPY and item.get_closest_marker("bpy") is not None:
            item.add_marker(skip)
