"""Fetch the wheels Luxmap's core needs and build one Blender extension zip per platform.

    .venv/bin/python tools/build_extension.py [--platforms linux-x64,windows-x64,...]
                                              [--out dist] [--no-fetch] [--blender BLENDER]

Platforms: linux-x64, windows-x64, macos-arm64, macos-x64 (default: all four, the manifest's
`platforms`). Each zip bundles its platform's wheels of every dependency but numpy (Blender
ships its own) for both Pythons Blender uses: 3.11 (Blender 4.2-5.0) and 3.13 (Blender 5.1+);
Blender installs the wheels that match its own Python and platform.

1. Reads the pinned dependencies from pyproject.toml, environment markers evaluated per Python.
2. `pip download --only-binary=:all: --platform TAG --python-version X.Y` for every platform
   and Python into wheels/ (a cache: wheels of other versions than the pins are removed).
   TAG is the newest platform tag asked for; pip accepts older ones. macOS asks for 13.0:
   embreex publishes macOS 13 wheels only, so the macOS zips need macOS 13 or later.
3. When building every platform, writes the wheel list into blender_manifest.toml (the
   committed list that tests/addon/test_extension.py checks against the pins).
4. Stages the extension's sources with a manifest naming the chosen platforms and their
   wheels under build/extension/, validates it and builds with Blender's own extension tool
   (`build --split-platforms`: one zip per platform, holding only that platform's wheels, its
   manifest carrying a generated `platforms`/`wheels` table): `blender --command extension …`
   when --blender is given, else `blender_ext.py` from the bpy module run by this Python.

Prints the zip paths, one a line, last. Exit status non-zero when a step fails; a failed
download says "pip download failed" on stderr (the tests that need the zips skip with it).
"""

from __future__ import annotations

import argparse
import glob
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib

try:
    from packaging.requirements import Requirement
except ImportError:  # a bare venv: pip vendors the same library
    from pip._vendor.packaging.requirements import Requirement

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MANIFEST = os.path.join(ROOT, "blender_manifest.toml")
WHEELS = os.path.join(ROOT, "wheels")
STAGE = os.path.join(ROOT, "build", "extension")
BUNDLED_BY_BLENDER = {"numpy"}

# The Pythons of the Blender versions the manifest admits.
PYTHONS = {"3.11": "Blender 4.2-5.0", "3.13": "Blender 5.1+"}

# Blender platform -> the pip --platform tag asked for (the newest accepted; pip also takes
# older tags of the same system and machine, e.g. manylinux_2_17, macosx_10_14, universal2).
PLATFORM_TAGS = {
    "linux-x64": "manylinux_2_28_x86_64",  # Blender 4.2+ needs glibc 2.28
    "windows-x64": "win_amd64",
    "macos-arm64": "macosx_13_0_arm64",  # embreex: macOS 13 wheels only
    "macos-x64": "macosx_13_0_x86_64",  # embreex: macOS 13 wheels only
}

# What the platform tag asked for admits, per platform: (glibc or macOS) version limits.
MAX_SYSTEM_VERSION = {"linux-x64": (2, 28), "macos-arm64": (13, 0), "macos-x64": (13, 0)}

# Files and folders of the checkout that are not part of the extension (never staged).
NOT_STAGED = {
    ".git",
    ".venv",
    ".venv313",
    "wheels",
    "build",
    "dist",
    "out",
    "tests",
    "bench",
    "sample_blends",
    "tools",
    "docs",
    "__pycache__",
    ".pytest_cache",
    ".ci",
}


class BuildError(Exception):
    pass


# -- wheel file names --------------------------------------------------------------------


def canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def wheel_tags(filename: str) -> tuple[str, str, list[str], list[str]]:
    """(distribution, version, python versions like "3.11", Blender platforms) of a wheel.

    Only the tags Luxmap's dependencies use are understood: cpXY (or cpXY + abi3: XY and
    later, reported as "3.XY+"), manylinux*_x86_64, win_amd64, macosx_*_arm64 / _x86_64 /
    _universal2. Compressed tag sets (a.b) count every member.
    """
    parts = os.path.basename(filename)[: -len(".whl")].split("-")
    if len(parts) not in (5, 6):
        raise ValueError(f"{filename}: not a wheel file name")
    dist, version, py, abi, plat = parts[0], parts[1], parts[-3], parts[-2], parts[-1]
    pythons = []
    for t in py.split("."):
        m = re.fullmatch(r"cp3(\d+)", t)
        if m:
            pythons.append(f"3.{m.group(1)}" + ("+" if "abi3" in abi.split(".") else ""))
    platforms = []
    for t in plat.split("."):
        if t.startswith("manylinux") and t.endswith("_x86_64"):
            platforms.append("linux-x64")
        elif t == "win_amd64":
            platforms.append("windows-x64")
        elif t.startswith("macosx_") and t.endswith(("_arm64", "_universal2")):
            platforms.append("macos-arm64")
        if t.startswith("macosx_") and t.endswith(("_x86_64", "_universal2")):
            platforms.append("macos-x64")
    return dist, version, sorted(set(pythons)), sorted(set(platforms))


def system_version(filename: str) -> tuple[int, int] | None:
    """The oldest glibc (manylinux) or macOS version the wheel's platform tags admit."""
    plat = os.path.basename(filename)[: -len(".whl")].split("-")[-1]
    versions = []
    for t in plat.split("."):
        m = re.match(r"(?:manylinux|macosx)_(\d+)_(\d+)_", t)
        if m:
            versions.append((int(m.group(1)), int(m.group(2))))
        elif t.startswith("manylinux2014"):
            versions.append((2, 17))
    return min(versions) if versions else None


def serves(filename: str, platform: str, python: str) -> bool:
    """Whether Blender on `platform` with Python `python` ("3.11") installs this wheel."""
    _, _, pythons, platforms = wheel_tags(filename)
    minor = int(python.split(".")[1])
    py_ok = any(p == python or (p.endswith("+") and int(p[2:-1]) <= minor) for p in pythons)
    return py_ok and platform in platforms


# -- what to bundle ----------------------------------------------------------------------


def requirements(python: str) -> list[str]:
    """The pinned dependencies for `python` ("3.11"), markers evaluated, numpy left out."""
    with open(os.path.join(ROOT, "pyproject.toml"), "rb") as f:
        deps = tomllib.load(f)["project"]["dependencies"]
    out = []
    for d in deps:
        req = Requirement(d)
        if req.marker is not None and not req.marker.evaluate(
            {"python_version": python, "python_full_version": python + ".0"}
        ):
            continue
        if canonical(req.name) not in BUNDLED_BY_BLENDER:
            out.append(f"{req.name}{req.specifier}")
    return out


def pins(python: str) -> dict[str, str]:
    """{canonical name: pinned version} of the bundled dependencies for `python`."""
    out = {}
    for r in requirements(python):
        name, _, version = r.partition("==")
        if not version:
            raise BuildError(f"pyproject.toml: {r!r} is not pinned with ==")
        out[canonical(name)] = version
    return out


def fetch(platforms: list[str]) -> dict[tuple[str, str], list[str]]:
    """Download the wheels; return {(platform, python): [file names in wheels/]}."""
    os.makedirs(WHEELS, exist_ok=True)
    got: dict[tuple[str, str], list[str]] = {}
    for plat in platforms:
        for py in PYTHONS:
            abi = "cp" + py.replace(".", "")
            with tempfile.TemporaryDirectory() as tmp:
                cmd = [
                    sys.executable,
                    "-m",
                    "pip",
                    "download",
                    "--quiet",
                    "--disable-pip-version-check",
                    "--only-binary=:all:",
                    "--no-deps",
                    "--python-version",
                    py,
                    "--implementation",
                    "cp",
                    "--abi",
                    abi,
                    "--platform",
                    PLATFORM_TAGS[plat],
                    "--dest",
                    tmp,
                    # reuse what is already in wheels/ (pip skips files it finds there)
                    "--find-links",
                    WHEELS,
                ] + requirements(py)
                proc = subprocess.run(cmd, capture_output=True, text=True)
                if proc.returncode != 0:
                    lines = proc.stderr.strip().splitlines()
                    raise BuildError(
                        f"pip download failed for {plat}, Python {py}: "
                        f"{lines[-1] if lines else proc.returncode}"
                    )
                names = []
                for path in sorted(glob.glob(os.path.join(tmp, "*.whl"))):
                    name = os.path.basename(path)
                    if not os.path.exists(os.path.join(WHEELS, name)):
                        shutil.move(path, os.path.join(WHEELS, name))
                    names.append(name)
            check_wheels(names, plat, py)
            got[(plat, py)] = names
    keep = {(canonical(d), v) for py in PYTHONS for d, v in pins(py).items()}
    for cached in glob.glob(os.path.join(WHEELS, "*.whl")):
        dist, version, _, _ = wheel_tags(cached)
        if (canonical(dist), version) not in keep:
            os.remove(cached)
    return got


def check_wheels(names: list[str], platform: str, python: str):
    """One wheel per pinned dependency, of the pinned version, that this Blender installs."""
    want = pins(python)
    have = {}
    for n in names:
        if serves(n, platform, python):
            dist, version, _, _ = wheel_tags(n)
            have.setdefault(canonical(dist), []).append((version, n))
    for dist, version in want.items():
        found = have.get(dist, [])
        if len(found) != 1 or found[0][0] != version:
            raise BuildError(
                f"{platform}, Python {python}: expected one {dist}=={version} wheel, "
                f"found {[n for _, n in found] or 'none'}"
            )


def listed_wheels(platforms: list[str]) -> dict[tuple[str, str], list[str]]:
    """The committed manifest's wheels per (platform, python), for --no-fetch."""
    with open(MANIFEST, "rb") as f:
        listed = [os.path.basename(w) for w in tomllib.load(f).get("wheels", [])]
    got = {}
    for plat in platforms:
        for py in PYTHONS:
            names = [n for n in listed if serves(n, plat, py)]
            missing = [n for n in names if not os.path.exists(os.path.join(WHEELS, n))]
            if missing:
                raise BuildError(f"--no-fetch but wheels/ lacks {', '.join(missing)}")
            check_wheels(names, plat, py)
            got[(plat, py)] = names
    return got


# -- manifests ---------------------------------------------------------------------------


def manifest_text(text: str, wheels: list[str], platforms: list[str]) -> str:
    """The manifest `text` with its `wheels = [...]` block and `platforms` line replaced."""
    block = "wheels = [\n" + "".join(f'  "./wheels/{w}",\n' for w in wheels) + "]"
    text, n = re.subn(r"(?ms)^wheels = \[.*?^\]", block, text)
    if n != 1:
        raise BuildError("blender_manifest.toml: no `wheels = [...]` block to rewrite")
    plats = "platforms = [" + ", ".join(f'"{p}"' for p in platforms) + "]"
    text, n = re.subn(r"(?m)^platforms = \[.*\]$", plats, text)
    if n != 1:
        raise BuildError("blender_manifest.toml: no `platforms = [...]` line to rewrite")
    return text


def update_committed_manifest(wheels: list[str]):
    with open(MANIFEST) as f:
        original = f.read()
    text = manifest_text(original, wheels, list(PLATFORM_TAGS))
    if text != original:
        with open(MANIFEST, "w") as f:
            f.write(text)
        print("build_extension: blender_manifest.toml's wheel list updated", file=sys.stderr)


def stage(wheels: list[str], platforms: list[str]) -> str:
    """A copy of the extension's files under build/extension with a manifest for `platforms`."""
    if os.path.exists(STAGE):
        shutil.rmtree(STAGE)
    for name in sorted(os.listdir(ROOT)):
        if name in NOT_STAGED or name.startswith("."):
            continue
        src, dst = os.path.join(ROOT, name), os.path.join(STAGE, name)
        if os.path.isdir(src):
            shutil.copytree(src, dst, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        elif name != "blender_manifest.toml":
            os.makedirs(STAGE, exist_ok=True)
            shutil.copy2(src, dst)
    os.makedirs(os.path.join(STAGE, "wheels"))
    for w in wheels:
        src, dst = os.path.join(WHEELS, w), os.path.join(STAGE, "wheels", w)
        try:
            os.link(src, dst)  # no copy of ~0.4 GB of wheels where links work
        except OSError:
            shutil.copy2(src, dst)
    with open(MANIFEST) as f:
        text = manifest_text(f.read(), wheels, platforms)
    with open(os.path.join(STAGE, "blender_manifest.toml"), "w") as f:
        f.write(text)
    return STAGE


# -- Blender's extension tool ------------------------------------------------------------


def blender_ext_script() -> str:
    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.submodule_search_locations:
        raise BuildError(
            "neither --blender nor the bpy module is available to build with "
            "(run this with the Python 3.11 .venv)"
        )
    for base in spec.submodule_search_locations:
        hits = glob.glob(
            os.path.join(base, "*", "scripts", "addons_core", "bl_pkg", "cli", "blender_ext.py")
        )
        if hits:
            return sorted(hits)[-1]
    raise BuildError("blender_ext.py not found in the bpy module")


def ext_command(blender: str | None) -> list[str]:
    if blender:
        return [blender, "--factory-startup", "--command", "extension"]
    return [sys.executable, blender_ext_script()]


def run(cmd: list[str], what: str) -> str:
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    out = (proc.stdout + proc.stderr).strip()
    if proc.returncode != 0 or "FATAL" in out:
        raise BuildError(f"{what} failed ({proc.returncode}):\n{out}")
    return out


def build(source: str, out_dir: str, blender: str | None) -> list[str]:
    os.makedirs(out_dir, exist_ok=True)
    cmd = ext_command(blender)
    run(cmd + ["validate", source], "validate")
    for z in glob.glob(os.path.join(out_dir, "luxmap-*.zip")):  # a rebuild replaces old zips
        os.remove(z)
    run(
        cmd + ["build", "--source-dir", source, "--output-dir", out_dir, "--split-platforms"],
        "build",
    )
    zips = sorted(glob.glob(os.path.join(out_dir, "luxmap-*.zip")))
    if not zips:
        raise BuildError("build wrote no zip")
    for z in zips:
        run(cmd + ["validate", z], f"validate {os.path.basename(z)}")
    return zips


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--platforms",
        default=",".join(PLATFORM_TAGS),
        help="comma-separated Blender platforms (default: all: " + ", ".join(PLATFORM_TAGS) + ")",
    )
    p.add_argument(
        "--out", default=os.path.join(ROOT, "dist"), help="output directory for the zips"
    )
    p.add_argument(
        "--no-fetch",
        action="store_true",
        help="use the wheels the manifest lists, from wheels/ (no network)",
    )
    p.add_argument("--blender", help="a Blender binary to build with (else blender_ext.py via bpy)")
    a = p.parse_args(argv)
    platforms = [x.strip() for x in a.platforms.split(",") if x.strip()]
    unknown = [x for x in platforms if x not in PLATFORM_TAGS]
    if unknown:
        print(
            f"build_extension: unknown platform {unknown[0]!r} (known: {', '.join(PLATFORM_TAGS)})",
            file=sys.stderr,
        )
        return 2
    platforms = [x for x in PLATFORM_TAGS if x in platforms]  # the manifest's order
    try:
        got = listed_wheels(platforms) if a.no_fetch else fetch(platforms)
        wheels = sorted({n for names in got.values() for n in names})
        if not a.no_fetch and platforms == list(PLATFORM_TAGS):
            update_committed_manifest(wheels)
        zips = build(stage(wheels, platforms), os.path.abspath(a.out), a.blender)
    except BuildError as exc:
        print(f"build_extension: {exc}", file=sys.stderr)
        return 1
    for z in zips:
        print(z)
    return 0


if __name__ == "__main__":
    sys.exit(main())
