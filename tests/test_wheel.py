"""The built wheel is complete: installed into a fresh virtual environment, it runs on its own.

The package data (shipped training configs, built-in scenes, the scene schema, the GLSL
shaders) is declared in ``pyproject.toml``; a file missing from that list works in an
editable checkout and breaks only after ``pip install``. This test builds the wheel, lists
its members, installs it (``--no-deps --no-index``: torch and the rest come from the system
through ``--system-site-packages``, nothing downloads) and runs the package from a folder
outside the repository. The system may hold an editable install of cildrive; the venv's
own site-packages come first on ``sys.path``, and the test asserts that the copy it runs
is the wheel's.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

pytest.importorskip("build", reason="building the wheel needs the 'build' package")
pytest.importorskip("wheel", reason="pyproject's build-system requires the 'wheel' package")

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "cildrive"
# The package-data globs of pyproject.toml, relative to src/cildrive.
PACKAGE_DATA = ("configs/*.yaml", "sim/scenes/*.yaml", "sim/*.json", "sim/shaders/*.glsl",
                "pretrained/*.pt")


def _clean_env() -> dict[str, str]:
    """The environment without anything that would put a source tree on sys.path."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP", "VIRTUAL_ENV")}
    env["PYTHONNOUSERSITE"] = "1"
    return env


def _run(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    proc = subprocess.run(args, cwd=cwd, env=_clean_env(), capture_output=True, text=True,
                          timeout=300, check=False)
    assert proc.returncode == 0, (f"{' '.join(map(str, args))} exited {proc.returncode}\n"
                                  f"stdout:\n{proc.stdout}\nstderr:\n{proc.stderr}")
    return proc


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The wheel built from a clean copy of the repository's sources.

    A copy, because setuptools leaves ``build/`` and ``*.egg-info`` beside the sources and
    a stale ``build/lib`` (from an earlier build) would be packed into the wheel, hiding a
    file that the package-data list misses.
    """
    tmp = tmp_path_factory.mktemp("wheel")
    tree = tmp / "tree"
    tree.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, tree / name)
    shutil.copytree(ROOT / "src", tree / "src", ignore=shutil.ignore_patterns(
        "__pycache__", "*.pyc", "*.egg-info"))
    dist = tmp / "dist"
    _run([sys.executable, "-m", "build", "--wheel", "--no-isolation", "--outdir", str(dist),
          str(tree)], cwd=tmp)
    wheels = sorted(dist.glob("cildrive-*.whl"))
    assert len(wheels) == 1, wheels
    return wheels[0]


@pytest.fixture(scope="module")
def venv(wheel: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh venv (system site-packages visible) with the wheel installed: its folder."""
    folder = tmp_path_factory.mktemp("venv") / "env"
    # No pip of its own: the system's pip (seen through --system-site-packages) installs
    # into the running interpreter's prefix, which is the venv. --ignore-installed: the
    # system's editable cildrive has the same version, and pip must neither skip the
    # wheel nor touch that install.
    _run([sys.executable, "-m", "venv", "--system-site-packages", "--without-pip",
          str(folder)], cwd=folder.parent)
    _run([str(_python(folder)), "-m", "pip", "install", "--no-deps", "--no-index",
          "--ignore-installed", "--no-compile", "--disable-pip-version-check", str(wheel)],
         cwd=folder.parent)
    return folder


def _python(venv: Path) -> Path:
    return venv / ("Scripts/python.exe" if os.name == "nt" else "bin/python")


def _site_packages(venv: Path) -> Path:
    found = sorted(venv.glob("lib/python*/site-packages")) or [venv / "Lib" / "site-packages"]
    return found[0].resolve()


def test_wheel_holds_the_package_data(wheel: Path) -> None:
    with zipfile.ZipFile(wheel) as zf:
        members = set(zf.namelist())
    for pattern in PACKAGE_DATA:
        expected = sorted(p.relative_to(PACKAGE.parent).as_posix() for p in PACKAGE.glob(pattern))
        assert expected, f"no source files match {pattern}: the test's list is stale"
        missing = [name for name in expected if name not in members]
        assert not missing, f"{wheel.name} lacks {missing} (pyproject's package-data?)"
    # and the code itself, including a module of the top layer
    assert "cildrive/cli/main.py" in members
    assert "cildrive/core/config.py" in members


def test_installed_package_is_the_wheels(venv: Path, tmp_path: Path) -> None:
    """Shipped configs resolve, and every file read comes from the venv, not the checkout."""
    script = (
        "import json, cildrive\n"
        "from importlib import resources\n"
        "from cildrive.training.config import SHIPPED_CONFIG_DIR, load_config\n"
        "from cildrive.sim.builtin import BUILTIN_SCENES\n"
        "from cildrive.sim.scene_io import scene_schema\n"
        "from cildrive.policy.checkpoint import load_checkpoint, resolve_checkpoint\n"
        "cfg = {n: load_config(n).name for n in ('cpu', 'paper', 'generalist')}\n"
        "shipped = str(resolve_checkpoint('pretrained:generalist'))\n"
        "recipe = load_checkpoint('pretrained:generalist')['recipe']['name']\n"
        "print(json.dumps({'file': cildrive.__file__, 'configs': str(SHIPPED_CONFIG_DIR),\n"
        "                  'names': cfg, 'scenes': sorted(BUILTIN_SCENES),\n"
        "                  'shipped': shipped, 'recipe': recipe,\n"
        "                  'schema': sorted(scene_schema()),\n"
        "                  'shader': resources.files('cildrive.sim').joinpath(\n"
        "                      'shaders', 'header.glsl').read_text()[:40]}))\n"
    )
    proc = _run([str(_python(venv)), "-c", script], cwd=tmp_path)
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    print("cildrive imported from", got["file"])
    site = _site_packages(venv)
    package_file = Path(got["file"]).resolve()
    assert package_file.is_relative_to(site), f"cildrive came from {package_file}, not {site}"
    assert not package_file.is_relative_to(ROOT)
    config_dir = Path(got["configs"]).resolve()
    assert config_dir.is_relative_to(site), config_dir
    for name in ("cpu", "paper", "generalist"):
        assert (config_dir / f"{name}.yaml").is_file()
    assert got["names"] == {"cpu": "cpu", "paper": "paper", "generalist": "generalist"}
    assert Path(got["shipped"]).resolve().is_relative_to(site) and got["recipe"] == "generalist"
    assert {"narrow_track", "parking_lot"} <= set(got["scenes"])
    assert got["schema"], "the scene schema read back empty"
    assert got["shader"].strip(), "the shaders read back empty"


def test_command_line_runs_from_the_venv(venv: Path, tmp_path: Path) -> None:
    module = _run([str(_python(venv)), "-m", "cildrive", "--help"], cwd=tmp_path)
    assert "usage:" in module.stdout and "train" in module.stdout
    script = venv / ("Scripts/cildrive.exe" if os.name == "nt" else "bin/cildrive")
    assert script.is_file(), "pip did not install the cildrive console script"
    train = _run([str(script), "train", "--help"], cwd=tmp_path)
    assert "usage: cildrive train" in train.stdout
