"""A non-editable install finds the shipped configs and DBC (hil_plant.shipped).

Builds a wheel of the working tree offline (``pip wheel --no-deps --no-build-isolation``, so the
setuptools of this venv builds it: ``.[test]`` brings one new enough), installs it into a fresh venv
whose dependencies come from this venv's site-packages (a .pth line: no network, and this venv's
editable hil_plant is not picked up, since .pth files in that folder are not run), then runs the
console script from a folder outside the repository.
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = ("configs", "dbc")
DATA_PREFIX = "share/hil_plant"


def _build_tool_missing() -> str | None:
    if importlib.util.find_spec("pip") is None:
        return "pip is not installed in this interpreter"
    if importlib.util.find_spec("setuptools") is None:
        return "setuptools (the build backend) is not installed; pip install -e '.[test]'"
    # Not imported: its distutils shim clashes with a distutils that pytest's plugins imported first.
    version = importlib.metadata.version("setuptools")
    if int(version.split(".")[0]) < 77:
        return f"setuptools {version} cannot build this pyproject (needs >= 77); pip install -e '.[test]'"
    return None


pytestmark = pytest.mark.skipif(_build_tool_missing() is not None, reason=str(_build_tool_missing()))


def _shipped_files() -> list[str]:
    """Every file under configs/ and dbc/, relative to the repository root."""
    files = []
    for folder in SHIPPED:
        for path in sorted((ROOT / folder).rglob("*")):
            if path.is_file() and not any(part.startswith(".") for part in path.parts):
                files.append(path.relative_to(ROOT).as_posix())
    return files


def _env(tmp: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "PIP_", "VIRTUAL_ENV"))}
    env["PIP_NO_INDEX"] = "1"
    env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"
    env["PYTHONNOUSERSITE"] = "1"
    env["PYTHONUSERBASE"] = str(tmp / "userbase")  # empty: the user site must not answer
    return env


def _run(args: list[str | Path], cwd: Path, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(a) for a in args], cwd=cwd, env=env, capture_output=True, text=True, timeout=240, check=False
    )


def offline_wheel(src: Path, tmp: Path, env: dict[str, str], pattern: str) -> Path:
    """The wheel of the project at ``src``, built offline with this venv's setuptools."""
    wheels = tmp / "wheels"
    build = _run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-w", wheels, src],
        tmp,
        env,
    )
    assert build.returncode == 0, build.stdout + build.stderr
    (wheel,) = wheels.glob(pattern)
    return wheel


def venv_with_wheel(
    venv: Path, wheel: Path, tmp: Path, env: dict[str, str], extra_paths: tuple[str, ...] = ()
) -> Path:
    """A fresh venv at ``venv`` with ``wheel`` installed offline; it sees ``extra_paths`` and this
    venv's packages through a .pth file (nothing is downloaded). Its python."""
    made = _run([sys.executable, "-m", "venv", "--without-pip", venv], tmp, env)
    assert made.returncode == 0, made.stderr
    python = venv / "bin" / "python"
    site_packages = Path(
        _run(
            [python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], tmp, env
        ).stdout.strip()
    )
    ours = sorted({sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]})
    (site_packages / "hil_plant_test_deps.pth").write_text("".join(f"{p}\n" for p in [*extra_paths, *ours]))
    install = _run(
        [sys.executable, "-m", "pip", "--python", python, "install", "--no-deps", "--no-index", wheel],
        tmp,
        env,
    )
    assert install.returncode == 0, install.stdout + install.stderr
    return python


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, dict[str, str]]:
    """(venv, wheel, env): the working tree built as a wheel and installed into a fresh venv."""
    tmp = tmp_path_factory.mktemp("packaging")
    env = _env(tmp)
    # Build from a copy, so neither the repo's build/ nor its egg-info goes into (or comes from) it.
    src = tmp / "src"
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.nbi", "*.nbc")
    for name in ("hil_plant", *SHIPPED):
        shutil.copytree(ROOT / name, src / name, ignore=ignore)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    wheel = offline_wheel(src, tmp, env, "hil_plant-*.whl")
    venv = tmp / "venv"
    venv_with_wheel(venv, wheel, tmp, env)
    return venv, wheel, env


def test_wheel_carries_every_shipped_file(installed: tuple[Path, Path, dict[str, str]]) -> None:
    _, wheel, _ = installed
    with zipfile.ZipFile(wheel) as archive:
        names = set(archive.namelist())
    version = wheel.name.split("-")[1]
    data = f"hil_plant-{version}.data/data/{DATA_PREFIX}"
    missing = [f for f in _shipped_files() if f"{data}/{f}" not in names]
    assert not missing, f"not in the wheel (add a [tool.setuptools.data-files] entry): {missing}"
    assert "hil_plant/py.typed" in names


def test_installed_cli_uses_the_installed_package_and_files(
    installed: tuple[Path, Path, dict[str, str]], tmp_path: Path
) -> None:
    venv, _, env = installed
    python = venv / "bin" / "python"
    where = _run(
        [
            python,
            "-c",
            "import hil_plant, hil_plant.shipped as s; "
            "print(hil_plant.__file__); print(s.shipped_dir('configs')); print(s.shipped_dir('dbc'))",
        ],
        tmp_path,
        env,
    )
    assert where.returncode == 0, where.stderr
    package, configs, dbc = (Path(line) for line in where.stdout.split())
    assert package.is_relative_to(venv), package
    assert not package.is_relative_to(ROOT), package
    assert configs == venv / DATA_PREFIX / "configs"
    assert dbc == venv / DATA_PREFIX / "dbc"

    out = tmp_path / "run.csv"
    hil_plant = venv / "bin" / "hil-plant"
    simulate = _run([hil_plant, "simulate", "hst", "--duration", "0.2", "--out", out], tmp_path, env)
    assert simulate.returncode == 0, simulate.stdout + simulate.stderr
    rows = out.read_text().splitlines()
    assert rows[0].startswith("time_s")
    assert len(rows) > 100  # 0.2 s at the 1 ms frame, plus the header

    listing = _run([hil_plant, "dbc"], tmp_path, env)
    assert listing.returncode == 0, listing.stdout + listing.stderr

    # `run` with its defaults: the hst config and the DBC, on python-can's virtual bus
    loop = _run([hil_plant, "run", "--json", "--simulated-time", "--duration", "0.2"], tmp_path, env)
    assert loop.returncode == 0, loop.stdout + loop.stderr
    summary = json.loads(loop.stdout.splitlines()[-1])
    assert summary["config"] == str(venv / DATA_PREFIX / "configs" / "hst_dasgupta2006.yaml")
    assert summary["frames"] == 200
    assert listing.stdout.startswith(f"{venv / DATA_PREFIX / 'dbc' / 'hil_plant.dbc'}: "), listing.stdout


def test_installed_cli_without_shipped_files_says_so(
    installed: tuple[Path, Path, dict[str, str]], tmp_path: Path
) -> None:
    venv, _, env = installed
    data = venv / DATA_PREFIX
    hidden = venv / "share" / "hil_plant.hidden"
    data.rename(hidden)
    try:
        hil_plant = venv / "bin" / "hil-plant"
        simulate = _run([hil_plant, "simulate", "hst", "--out", tmp_path / "x.csv"], tmp_path, env)
        listing = _run([hil_plant, "dbc"], tmp_path, env)
    finally:
        hidden.rename(data)
    assert simulate.returncode == 2, simulate.stderr
    assert simulate.stderr.startswith("error: configs: shipped folder not found (looked in ")
    assert str(data / "configs") in simulate.stderr
    assert listing.returncode == 2, listing.stderr
    assert listing.stderr.startswith("error: dbc: shipped folder not found (looked in ")
    for result in (simulate, listing):
        assert "Traceback" not in result.stderr
        assert result.stderr.count("\n") == 1
