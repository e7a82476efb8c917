"""Shared set-up of the add-on tests (import after `pytest.importorskip("bpy")`): the
sample-scene builders (sample_blends/make_samples.py) and Luxmap registered from this
checkout, once, in the pytest process's one bpy session."""

import importlib
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "sample_blends"))
import make_samples as ms  # noqa: E402

lux = ms.ensure_luxmap()


def luxmap_module(name: str):
    """A module of the registered Luxmap package, e.g. "addon.export" or "core.render"."""
    return importlib.import_module(f"{lux.__name__}.{name}")
