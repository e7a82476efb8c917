"""The allocator setting a tracer makes (tracing/tracer.py `retain_freed_memory`): freed
blocks of the ray loops' sizes are reused without fresh page faults."""

from __future__ import annotations

import ctypes
import os
import subprocess
import sys
import threading

import numpy as np
import pytest

from luxmap.core.tracing.tracer import Tracer, retain_freed_memory
from tests.fixtures.scenes import cube_scene

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))


def _glibc() -> bool:
    try:
        return sys.platform.startswith("linux") and hasattr(
            ctypes.CDLL(None), "gnu_get_libc_version"
        )
    except OSError:
        return False


@pytest.mark.skipif(not _glibc(), reason="the setting applies to glibc only")
def test_a_tracer_keeps_freed_memory_for_reuse():
    resource = pytest.importorskip("resource")
    Tracer(cube_scene())
    assert retain_freed_memory()
    n = (3 << 19) // 8  # 1.5 MiB: a bounce's (N, 3) float64 rows at 65 k photons

    def bounce():  # six temporaries alive at once, written (every page touched), freed
        rows = [np.ones(n) for _ in range(6)]
        del rows

    bounce()  # the heap grown once
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(8):
        bounce()
    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before
    # glibc's defaults return the freed 9 MiB and fault in its 2304 pages again each
    # round (18 k faults in all)
    assert faults < 2304, faults


@pytest.mark.skipif(not _glibc(), reason="the setting applies to glibc only")
def test_a_worker_thread_reuses_the_memory_the_main_thread_freed():
    resource = pytest.importorskip("resource")
    Tracer(cube_scene())
    n = (3 << 19) // 8
    rows = [np.ones(n) for _ in range(6)]  # the heap grown on the main thread, freed
    del rows
    faults = []

    def worker():  # a fresh thread, as each photon batch's pool makes
        before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        for _ in range(4):
            rows = [np.ones(n) for _ in range(6)]
            del rows
        faults.append(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)

    t = threading.Thread(target=worker)
    t.start()
    t.join()
    # a heap of the thread's own would fault in its 2304 pages at least once
    assert faults[0] < 2304, faults


def test_a_host_process_can_keep_its_allocator():
    """`allow_allocator_tuning(heap=False, one_arena=False)` before the first tracer: the
    tracer leaves the allocator alone."""
    code = (
        "from luxmap.core.tracing.tracer import Tracer, allow_allocator_tuning, "
        "retain_freed_memory\n"
        "from tests.fixtures.scenes import cube_scene\n"
        "allow_allocator_tuning(heap=False, one_arena=False)\n"
        "Tracer(cube_scene())\n"
        "print(retain_freed_memory())\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT
    )
    assert out.stdout.strip() == "False"
