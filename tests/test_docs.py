"""The documentation says what the code and CI do: the README's two commands are the ones
.ci/run runs, its links and picture exist, docstrings cite sections of docs/method.md that
exist, and bench/README.md is what bench/report.py writes from bench/out/*.json."""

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
    blocks = re.findall(r"(?m)^    (\S.*)$", text[:text.index("## What it computes")])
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
    for path in set(re.findall(r"`((?:docs|bench|tools|sample_blends|tests)/[\w./-]+)`", text)) | \
            set(re.findall(r"\]\(([\w./-]+)\)", text)):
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
                missing += [f"{rel}: §{n}" for n in re.findall(r"docs/method\.md §(\d+)", text)
                            if n not in sections]
    assert not stale, f"cite docs/method.md sections, not the old METHOD file: {stale}"
    assert not missing, missing


def test_bench_readme_is_generated_from_the_records():
    spec = importlib.util.spec_from_file_location("bench_report", os.path.join(ROOT, "bench", "report.py"))
    report = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(report)
    assert _read("bench", "README.md") == report.generate(), "run bench/report.py"
