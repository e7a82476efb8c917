"""The progress interface: every long phase of a bake says how far it is.

A progress callback is any callable ``progress(fraction, message)``: `fraction` the whole
run's share done (0..1, non-decreasing within a run), `message` one line saying what is
being done ("map: pass 3, 120,000 elements kept, 40,000 to test"). Core algorithms never
print; they call the callback they were given (or none). `Phase` maps a phase's own 0..1
onto its slice of the whole run, so the map refinement, photons, gather and images each
report in their own terms.

The command lines print through `line_printer` (stderr, at most one line per interval and
every phase's first line); the add-on's operators feed the same callbacks to Blender's
progress bar.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import Protocol


class Progress(Protocol):
    """``progress(fraction, message)``: see the module docstring."""

    def __call__(self, fraction: float, message: str) -> None: ...


def silent(fraction: float, message: str) -> None:
    """A progress callback that reports nothing."""


class Phase:
    """The slice [start, stop] of the whole run's progress for one phase named `name`:
    ``phase(f, detail)`` reports start + f·(stop − start) with the message "name: detail"."""

    def __init__(self, progress: Progress | None, start: float, stop: float, name: str):
        self.progress = progress or silent
        self.start, self.stop, self.name = float(start), float(stop), name

    def __call__(self, fraction: float, detail: str = "") -> None:
        f = min(max(float(fraction), 0.0), 1.0)
        self.progress(
            self.start + f * (self.stop - self.start),
            f"{self.name}: {detail}" if detail else self.name,
        )

    def sub(self, start: float, stop: float, name: str | None = None) -> Phase:
        """The part [start, stop] (of this phase's own 0..1) as a phase of its own."""
        w = self.stop - self.start
        return Phase(
            self.progress, self.start + start * w, self.start + stop * w, name or self.name
        )


def line_printer(stream=None, interval_s: float = 1.0, clock: Callable[[], float] = time.monotonic):
    """A progress callback for command lines: prints "[ 12.5%] message" lines to `stream`
    (stderr), at most one per `interval_s` seconds, except that a new phase's first line
    (the text before the first colon changes) and the end (fraction 1) always print."""
    last = {"t": -float("inf"), "phase": None}

    def progress(fraction: float, message: str) -> None:
        out = stream if stream is not None else sys.stderr
        now = clock()
        phase = message.split(":", 1)[0]
        if now - last["t"] < interval_s and fraction < 1.0 and phase == last["phase"]:
            return
        last["t"], last["phase"] = now, phase
        print(f"[{100 * fraction:5.1f}%] {message}", file=out, flush=True)

    return progress
