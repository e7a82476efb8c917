"""Real models: every file of the corpus (bench/corpus/corpus.json, fetched by
bench/corpus/fetch.py) run as whole processes through the add-on's command line.

Per file, one at a time: `python -m luxmap.addon.cli FILE info` (its wall time and peak
memory), then bench/corpus_child.py (load, the quick calculation grid over the floors, the
default bake through the command line's `bake`): wall time of the whole process and of
each step, peak resident memory of the child (from wait4), the notes the bake printed, and
Eavg ± its standard error over the grid; then the same child with a one-round progressive
bake (`bake --rounds 1`): its whole process is the time to a first complete result, with
its grid's Eavg ± s.e. A child over --max-rss is killed and recorded as such; one over
--timeout likewise. The targets (issue 19): info and a first result within 10 s, a default
bake within 60 s, within 4 GiB.

    .venv/bin/python bench/bench_corpus.py [--only NAME ...] [--timeout 150] [--max-rss 4G]

Writes bench/out/corpus.json (bench/record.py) and the chart bench/out/corpus.png;
bench/report.py puts both into bench/README.md. With --only, the other files' rows of the
last record are kept as they were; every row says which commit and date measured it
("measured"), and the core's phases (map, photons, gather; "core_timings").
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(HERE, "corpus"))

from fetch import cached_path, entries  # noqa: E402
from record import OUT, Run  # noqa: E402

#: the targets per file (issue 19); the first result's is the whole process's
INFO_TARGET_S = 10.0
FIRST_TARGET_S = 10.0
BAKE_TARGET_S = 60.0
MEMORY_TARGET_BYTES = 4 << 30


def _size(text: str) -> int:
    units = {"K": 1 << 10, "M": 1 << 20, "G": 1 << 30}
    t = text.strip().upper().rstrip("B")
    return int(float(t[:-1]) * units[t[-1]]) if t and t[-1] in units else int(float(t))


def run_child(cmd: list[str], timeout_s: float, max_rss: int) -> dict:
    """Run `cmd`; returns wall and CPU seconds, peak RSS (bytes, from wait4), exit status and
    why it was stopped (None, 'timeout', 'memory'). Polls the child's resident memory so that a
    run over `max_rss` is killed before it takes the machine."""
    t0 = time.perf_counter()
    p = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True
    )
    stopped = None
    out_chunks: list[bytes] = []
    err_chunks: list[bytes] = []
    import threading

    def drain(stream, into):
        for chunk in iter(lambda: stream.read(65536), b""):
            into.append(chunk)

    threads = [
        threading.Thread(target=drain, args=(p.stdout, out_chunks), daemon=True),
        threading.Thread(target=drain, args=(p.stderr, err_chunks), daemon=True),
    ]
    for th in threads:
        th.start()
    while True:
        pid, status, ru = os.wait4(p.pid, os.WNOHANG)
        if pid:
            break
        if time.perf_counter() - t0 > timeout_s:
            stopped = "timeout"
        else:
            try:
                with open(f"/proc/{p.pid}/status") as f:
                    rss = next(int(x.split()[1]) * 1024 for x in f if x.startswith("VmRSS"))
                if rss > max_rss:
                    stopped = "memory"
            except (OSError, StopIteration):
                pass
        if stopped:
            os.killpg(p.pid, signal.SIGKILL)
            pid, status, ru = os.wait4(p.pid, 0)
            break
        time.sleep(0.05)
    wall = time.perf_counter() - t0
    for th in threads:
        th.join(timeout=5)
    return {
        "wall_s": wall,
        # CPU seconds of the child (user + system): on a shared machine the wall time
        # grows with the load, this much less
        "cpu_s": ru.ru_utime + ru.ru_stime,
        "peak_rss_bytes": ru.ru_maxrss * 1024,
        "exit": os.waitstatus_to_exitcode(status),
        "stopped": stopped,
        "stdout": b"".join(out_chunks).decode(errors="replace"),
        "stderr_tail": b"".join(err_chunks).decode(errors="replace")[-2000:],
    }


def measure(entry: dict, timeout_s: float, max_rss: int) -> dict:
    path = cached_path(entry)
    row = {k: entry[k] for k in ("name", "repo", "commit", "path")}
    py = sys.executable
    info = run_child([py, "-m", "luxmap.addon.cli", path, "info"], timeout_s, max_rss)
    row["info_s"] = info["wall_s"]
    row["info_peak_rss_bytes"] = info["peak_rss_bytes"]
    row["info_exit"] = info["exit"]
    row["info_stopped"] = info["stopped"]
    try:
        summary = json.loads(info["stdout"])
        row["info_triangles"] = summary["scene"].get("triangles")
        row["info_lights"] = len(summary.get("lights", []))
        row["info_warnings"] = summary.get("warnings", [])
    except (ValueError, KeyError, TypeError):
        row["info_error"] = info["stderr_tail"][-600:]
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "child.json")
        bake = run_child([py, os.path.join(HERE, "corpus_child.py"), path, out], timeout_s, max_rss)
        row["process_s"] = bake["wall_s"]
        row["process_cpu_s"] = bake["cpu_s"]
        row["peak_rss_bytes"] = bake["peak_rss_bytes"]
        row["exit"] = bake["exit"]
        row["stopped"] = bake["stopped"]
        if os.path.isfile(out):
            with open(out) as f:
                row.update({k: v for k, v in json.load(f).items() if k != "peak_rss_bytes"})
        if bake["stopped"] or bake["exit"] != 0 or not os.path.isfile(out):
            # where it was: the bake's last progress lines
            row["stderr_tail"] = bake["stderr_tail"][-1200:]
    row["grid_surface"] = _grid_surface(row)
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "child.json")
        cmd = [py, os.path.join(HERE, "corpus_child.py"), path, out, "--rounds", "1"]
        first = run_child(cmd, timeout_s, max_rss)
        rec = {}
        if os.path.isfile(out):
            with open(out) as f:
                rec = json.load(f)
    ok = not first["stopped"] and first["exit"] == 0 and rec.get("bake_rc") == 0
    row["first"] = {
        "process_s": first["wall_s"],
        "cpu_s": first["cpu_s"],
        "bake_s": rec.get("bake_s"),
        "peak_rss_bytes": first["peak_rss_bytes"],
        "stopped": first["stopped"],
        "ok": ok,
        "grid_surface": _grid_surface(rec),
    }
    return row


def _grid_surface(rec: dict) -> dict | None:
    """The quick grid's row of a child's surfaces, or None."""
    return next(
        (s for s in rec.get("surfaces", []) if s.get("name", "").startswith("Calculation Grid")),
        None,
    )


def chart(rows: list[dict], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    names = [r["name"] for r in rows]
    y = np.arange(len(rows))
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 0.45 * len(rows) + 1.5), sharey=True)
    info = [r.get("info_s", 0) for r in rows]
    bake = [r.get("bake_s") or r.get("process_s", 0) for r in rows]
    a.barh(y - 0.2, info, 0.4, label="info (whole process)")
    a.barh(y + 0.2, bake, 0.4, label="default bake")
    a.axvline(INFO_TARGET_S, color="C0", ls=":", lw=1)
    a.axvline(BAKE_TARGET_S, color="C1", ls=":", lw=1)
    a.set_xscale("log")
    a.set_xlabel("seconds (dotted: targets 10 s, 60 s)")
    a.set_yticks(y, names)
    a.invert_yaxis()
    a.legend(loc="lower right", fontsize=8)
    b.barh(y, [r.get("peak_rss_bytes", 0) / 2**30 for r in rows], 0.5, color="C2")
    b.axvline(MEMORY_TARGET_BYTES / 2**30, color="C2", ls=":", lw=1)
    b.set_xlabel("peak memory of the bake process (GiB; dotted: 4 GiB)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def _with_kept_rows(rows: list[dict]) -> list[dict]:
    """`rows` and, in the manifest's order, the last record's rows of the files not run
    now (each with the commit and date that measured it)."""
    path = os.path.join(OUT, "corpus.json")
    if not os.path.isfile(path):
        return rows
    with open(path) as f:
        old = json.load(f)
    prov = old.get("provenance", {})
    before = {r["name"]: r for r in old.get("rows", [])}
    for r in before.values():
        r.setdefault("measured", {k: prov.get(k) for k in ("commit", "date")})
    now = {r["name"]: r for r in rows}
    return [
        now.get(e["name"]) or before[e["name"]]
        for e in entries()
        if e["name"] in now or e["name"] in before
    ]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", help="names from the manifest")
    ap.add_argument("--timeout", type=float, default=150.0, help="seconds per process")
    ap.add_argument("--max-rss", default="4G", help="kill a process above this memory")
    args = ap.parse_args(argv)
    run = Run("corpus")
    measured = {k: run.provenance[k] for k in ("commit", "date")}
    rows = []
    for e in entries(args.only):
        if not os.path.isfile(cached_path(e)):
            print(f"{e['name']}: not in the cache (run bench/corpus/fetch.py)", file=sys.stderr)
            continue
        load = os.getloadavg()[0]
        row = measure(e, args.timeout, _size(args.max_rss))
        row["load_1min"] = round(load, 2)
        row["measured"] = measured
        rows.append(row)
        g = row.get("grid_surface") or {}
        ea = g.get("e_avg")
        first = row["first"]
        print(
            f"{e['name']}: info {row['info_s']:.1f} s, first result {first['process_s']:.1f} s"
            f" ({first['cpu_s']:.0f} CPU s)"
            f"{'' if first['ok'] else ' (' + (first['stopped'] or 'failed') + ')'}, "
            f"bake {row.get('bake_s', float('nan')):.1f} s"
            f" (process {row['process_s']:.1f} s, {row['process_cpu_s']:.0f} CPU s"
            f"{', ' + row['stopped'] if row['stopped'] else ''}), "
            f"{row['peak_rss_bytes'] / 2**30:.2f} GiB, "
            + (
                f"grid Eavg {ea:.1f} ± {g.get('stderr_avg') or 0:.2g} lx"
                if ea is not None
                else "no grid"
            )
            + f", load {load:.1f}",
            flush=True,
        )
    if args.only:
        rows = _with_kept_rows(rows)
    chart(rows, os.path.join(OUT, "corpus.png"))
    run.save(
        {
            "targets": {
                "info_s": INFO_TARGET_S,
                "first_s": FIRST_TARGET_S,
                "bake_s": BAKE_TARGET_S,
                "memory_bytes": MEMORY_TARGET_BYTES,
            },
            "timeout_s": args.timeout,
            "rows": rows,
        }
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
