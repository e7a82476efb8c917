"""The documentation says what the code and CI do: the README's two commands are the ones
.ci/run runs, its links and picture exist, docstrings cite sections of docs/method.md that
exist, bench/README.md is what bench/report.py writes from bench/out/*.json, and the figures
the README's known limits quote are figures of that file."""

import importlib.util
import os
import re
import struct

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _read(*parts):
    with open(os.path.join(ROOT, *parts), encoding="utf-8") as f:
        return f.read()


def _readme_commands():
    text = _read("README.md")
    blocks = re.findall(r"(?m)^    (\S.*)$", text[: text.index("## What it computes")])
    return blocks


def test_the_readme_commands_are_what_ci_runs():
    setup, tests = _readme_commands()[:2]
    assert setup.startswith("bash tools/setup.sh") and "sample_blends/cube.blend bake" in setup
    assert tests == ".venv/bin/python -m pytest -q tests"
    ci = [line.strip() for line in _read(".ci", "run").splitlines()]
    assert setup in ci and tests in ci
    assert ci.index(setup) < ci.index(tests)


def test_readme_is_short_and_its_links_and_picture_exist():
    text = _read("README.md")
    assert len(text.encode()) <= 6 * 1024 + 512
    for path in set(
        re.findall(r"`((?:docs|bench|tools|sample_blends|tests)/[\w./-]+)`", text)
    ) | set(re.findall(r"\]\(([\w./-]+)\)", text)):
        assert os.path.exists(os.path.join(ROOT, path)), path
    png = os.path.join(ROOT, "docs", "img", "office_illuminance.png")
    with open(png, "rb") as f:
        head = f.read(24)
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", head[16:24])
    assert width >= 320 and height >= 180


def test_method_citations_name_sections_that_exist():
    sections = set(re.findall(r"(?m)^## (\d+)\. ", _read("docs", "method.md")))
    assert sections >= {"1", "2", "3", "4", "5", "6"}
    stale, missing = [], []
    for top in ("core", "addon", "tests", "bench", "sample_blends", "tools"):
        for dirpath, _, files in os.walk(os.path.join(ROOT, top)):
            for f in files:
                if not f.endswith((".py", ".md")):
                    continue
                path = os.path.join(dirpath, f)
                text = open(path, encoding="utf-8").read()
                rel = os.path.relpath(path, ROOT)
                if re.search(r"\bMETHOD(\.md)? §", text):
                    stale.append(rel)
                missing += [
                    f"{rel}: §{n}"
                    for n in re.findall(r"docs/method\.md §(\d+)", text)
                    if n not in sections
                ]
    assert not stale, f"cite docs/method.md sections, not the old METHOD file: {stale}"
    assert not missing, missing


def test_bench_readme_is_generated_from_the_records():
    spec = importlib.util.spec_from_file_location(
        "bench_report", os.path.join(ROOT, "bench", "report.py")
    )
    report = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(report)
    assert _read("bench", "README.md") == report.generate(), "run bench/report.py"


def test_readme_limits_quote_measured_figures_from_the_bench_records():
    """A speed or accuracy figure in the README's known limits (a percentage, seconds, a
    rate) is a measurement: bench/README.md (generated from bench/out/*.json, the test
    above) must state it, on a line that shares a word of six letters or more with the
    limit ("forward", "target", ...), so the README cannot keep a figure the records no
    longer hold."""
    text = _read("README.md")
    limits = text[text.index("## Known limits") : text.index("## More")]
    bullets = [" ".join(b.split()) for b in limits.split("\n- ")[1:]]
    bench = [line.lower() for line in _read("bench", "README.md").splitlines()]
    figures, missing = 0, []
    for bullet in bullets:
        words = {w for w in re.findall(r"[a-z]{6,}", bullet.lower())}
        for n, unit in re.findall(r"(\d+(?:\.\d+)?) ?(%|s\b|M rays/s|×)", bullet):
            figures += 1
            pattern = rf"(?<![\d.]){re.escape(n)} ?{re.escape(unit.lower())}"
            if not any(
                re.search(pattern, line) and any(w in line for w in words) for line in bench
            ):
                missing.append(f"{n} {unit} ({bullet[:60]}…)")
    assert figures >= 2, "the known limits quote no figure: this test checks nothing"
    assert not missing, f"README figures that no bench record states: {missing}"


def test_the_test_files_the_docs_name_exist():
    """A `tests/...py` path named in the README, CONTRIBUTING, docs/ or a docstring or comment
    of the code exists (the tests moved into folders once; a stale path sends a reader
    nowhere)."""
    texts = [
        "README.md",
        "CONTRIBUTING.md",
        "pyproject.toml",
        os.path.join("bench", "earlier_figures.md"),
    ]
    texts += [
        os.path.join("docs", f) for f in os.listdir(os.path.join(ROOT, "docs")) if f.endswith(".md")
    ]
    for top in ("core", "addon", "tests", "bench", "tools", "sample_blends"):
        for dirpath, dirs, files in os.walk(os.path.join(ROOT, top)):
            dirs[:] = [d for d in dirs if d != "__pycache__"]
            texts += [
                os.path.relpath(os.path.join(dirpath, f), ROOT) for f in files if f.endswith(".py")
            ]
    missing = []
    for rel in texts:
        for path in re.findall(r"\btests/[\w/]+\.py\b", _read(rel)):
            if not os.path.exists(os.path.join(ROOT, path)):
                missing.append(f"{rel}: {path}")
    assert not missing, "paths to test files that do not exist:\n" + "\n".join(missing)


def test_the_layer_lists_name_every_layer():
    """docs/design.md's layer tables and CONTRIBUTING's one-line list name every layer that
    tests/test_layout.py enforces (core's subpackages, the add-on's folders), so a new
    subpackage cannot be left out of them."""
    from tests import test_layout

    design, contributing = _read("docs", "design.md"), _read("CONTRIBUTING.md")
    rules = " ".join(contributing[contributing.index("## Layout and import rules") :].split())
    missing = []
    for name in test_layout.LAYER:
        if name == "__init__":
            continue
        cells = (f"| `{name}.py` |", f"| `{name}/` |")
        if not any(c in design for c in cells):
            missing.append(f"docs/design.md's core table: {name}")
        if not re.search(
            rf"(?<![\w/]){re.escape(name)}(?![\w/])", rules.split("), the import rule")[0]
        ):
            missing.append(f"CONTRIBUTING's layer list: {name}")
    for name in test_layout.ADDON_LAYER:
        cell = f"`addon/{name}.py`" if name in ("cli", "__init__") else f"`addon/{name}/`"
        if cell not in design:
            missing.append(f"docs/design.md's add-on table: {cell}")
    assert not missing, missing
