"""Where a benchmark's figures came from: every bench script saves its JSON through `save`.

    from record import Run            # bench/ is the script's folder
    run = Run("cube_bench")           # notes the start: date, commit, CPU, load average
    ...
    run.save({"rows": rows, ...})     # bench/out/cube_bench.json with a "provenance" block

The provenance block: UTC date, git commit (with "-dirty" and the list of tracked files that
differ from it),
CPU model and logical cores, the 1-minute load average at the start and at the end (the
machine is shared: a load above the core count means the times are inflated), Python, numpy
and Luxmap versions, and the command line. `bench/report.py` turns every bench/out/*.json
into bench/README.md.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
OUT = os.path.join(HERE, "out")


def _git(*args) -> str:
    try:
        return subprocess.run(
            ["git", *args], cwd=ROOT, capture_output=True, text=True, timeout=10
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return ""


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _load() -> float | None:
    try:
        return round(os.getloadavg()[0], 2)
    except OSError:
        return None


class Run:
    """One benchmark run: provenance noted at the start, JSON written at the end."""

    def __init__(self, name: str):
        self.name = name
        commit = _git("rev-parse", "HEAD").strip()
        dirty = _git("status", "--porcelain", "--untracked-files=no").rstrip("\n")
        try:
            import numpy

            numpy_version = numpy.__version__
        except ImportError:
            numpy_version = None
        try:
            from luxmap.core import __version__ as luxmap_version
        except ImportError:
            luxmap_version = None
        self.provenance = {
            "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
            "commit": (commit[:12] + ("-dirty" if dirty else "")) if commit else "unknown",
            # tracked files that differed from that commit (a benchmark script being edited
            # is not a change of the code measured; a core file is)
            "uncommitted": sorted(line[3:] for line in dirty.splitlines() if line.strip()),
            "cpu": cpu_model(),
            "logical_cores": os.cpu_count(),
            "load_1min_start": _load(),
            "python": platform.python_version(),
            "numpy": numpy_version,
            "luxmap": luxmap_version,
            "command": " ".join([os.path.relpath(sys.argv[0], ROOT)] + sys.argv[1:]),
        }

    @property
    def path(self) -> str:
        return os.path.join(OUT, self.name + ".json")

    def save(self, data: dict) -> str:
        """Write bench/out/<name>.json: `data` plus the provenance block. Returns the path."""
        os.makedirs(OUT, exist_ok=True)
        prov = dict(self.provenance, load_1min_end=_load())
        with open(self.path, "w") as f:
            json.dump({"provenance": prov, **data}, f, indent=1)
            f.write("\n")
        print(
            f"wrote {os.path.relpath(self.path, ROOT)} (commit {prov['commit']}, load "
            f"{prov['load_1min_start']} -> {prov['load_1min_end']} on {prov['logical_cores']} cores)"
        )
        return self.path
