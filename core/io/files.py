"""Result files: output paths checked before the work, reports as strict JSON.

`check_output_path(path, option)` makes sure a result can be written before a bake starts
(creating its folder), so a finished bake is never lost to an unwritable path.
`finite_or_null(obj)` maps every non-finite float (and NumPy scalars and arrays) of a
JSON-able structure to None (JSON has no NaN or Infinity); `write_json(path, obj)` writes it
with allow_nan=False through a temporary file (a result file is never half-written) and
says in obj["warnings"] how many values became null and why.
"""

from __future__ import annotations

import json
import math
import os

import numpy as np


class OutputPathError(ValueError):
    """An output path that cannot be written; the message names the option."""


def check_output_path(path: str | None, option: str):
    """Make sure `path` can be written before anything is computed: create its folder;
    refuse a folder as the path, a file where a folder is needed, or no permission."""
    if not path or path == "-":
        return
    full = os.path.abspath(path)
    if os.path.isdir(full):
        raise OutputPathError(f"{option} {path!r} is a folder; give a file name")
    folder = os.path.dirname(full)
    up = folder
    while not os.path.exists(up):
        up = os.path.dirname(up)
    if not os.path.isdir(up):
        raise OutputPathError(f"{option} {path!r}: {up!r} is a file, not a folder")
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as exc:
        raise OutputPathError(
            f"{option} {path!r}: cannot create the folder {folder!r} ({exc.strerror or exc})"
        ) from None
    if not os.access(folder, os.W_OK) or (os.path.exists(full) and not os.access(full, os.W_OK)):
        raise OutputPathError(f"{option} {path!r} cannot be written (no permission)")


def finite_or_null(obj, count: list | None = None):
    """A copy of `obj` with NaN/±inf as None (their number added to count[0] if given)."""
    count = [0] if count is None else count
    if isinstance(obj, float):
        if math.isfinite(obj):
            return obj
        count[0] += 1
        return None
    if isinstance(obj, dict):
        return {k: finite_or_null(v, count) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_or_null(v, count) for v in obj]
    if isinstance(obj, np.ndarray):
        return finite_or_null(obj.tolist(), count)
    if isinstance(obj, np.generic):
        return finite_or_null(obj.item(), count)
    return obj


NULL_NOTE = (
    "{n} values that are not finite numbers (no estimate: e.g. a standard error from "
    "one randomisation) are written as null"
)


def dumps(obj, indent: int | None = 1, default=None) -> tuple[str, int]:
    """(strict JSON text of obj, how many values became null); a note is appended to a
    top-level "warnings" list when any did."""
    count = [0]
    clean = finite_or_null(obj, count)
    if count[0] and isinstance(clean, dict):
        clean.setdefault("warnings", []).append(NULL_NOTE.format(n=count[0]))
    text = json.dumps(
        clean, indent=indent, allow_nan=False, default=default if default is not None else str
    )
    return text, count[0]


def write_json(path: str, obj, indent: int | None = 1) -> int:
    """Write obj as strict JSON to path (atomically); returns how many values became null."""
    text, n = dumps(obj, indent)
    tmp = f"{path}.tmp{os.getpid()}"
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text + "\n")
    os.replace(tmp, path)
    return n


def stdout_closed(prog: str) -> int:
    """After a BrokenPipeError on stdout (the reader, e.g. `| head`, stopped reading): point
    stdout at the null device, so that the interpreter's final flush raises no second error,
    say so in one sentence on stderr and return exit status 1. Files already written stay."""
    import os
    import sys

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):
        pass
    print(
        f"{prog}: stdout was closed before the output ended (the reader stopped reading); "
        "files already written are complete",
        file=sys.stderr,
    )
    return 1
