"""A wheel built from the repository carries every package, subpackage and data file, and the
`shieldbench` command installed from it works outside the repository.

No network: the wheel is built with `--no-build-isolation --no-deps`, and the fresh virtual
environment reuses the dependencies of the running one (warp, newton, numpy, torch, typer, ...)
through a `.pth` line. That line only puts the running environment's site-packages on sys.path;
the `.pth` files in it, among them the editable install of shieldbench, are not processed, so the
`scenes`, `shields`, ... imported in the fresh environment are the wheel's.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("robots", "scenes", "shields", "baselines", "benchmark")
REQUIRED = (
    "scenes/scenes.toml",
    "robots/iiwa7/iiwa7.urdf",
    "shields/kinematic/kernels.py",
    "benchmark/perf/__init__.py",
)
# Build outputs and caches of the checkout stay out of the copy the wheel is built from: a stale
# build/lib would otherwise be packed into the wheel and hide a file missing from the configuration.
_NOT_COPIED = shutil.ignore_patterns(
    ".git", ".venv", "venv", "build", "dist", "*.egg-info", "__pycache__", "*.pyc",
    ".pytest_cache", ".hypothesis", ".gpu", "out",
)


def _run(cmd, *, cwd, env=None, timeout=300):
    proc = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)
    assert proc.returncode == 0, (
        f"{' '.join(map(str, cmd))} exited {proc.returncode}\n--- stdout ---\n{proc.stdout[-4000:]}"
        f"\n--- stderr ---\n{proc.stderr[-4000:]}")
    return proc


def _git_package_files() -> list[str] | None:
    """Files git tracks under the five packages (and that exist in the working tree), or None."""
    git = shutil.which("git")
    if git is None:
        return None
    proc = subprocess.run([git, "-C", str(ROOT), "ls-files", "-z", "--", *PACKAGES],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        return None
    files = [f for f in proc.stdout.split("\0") if f]
    return sorted(f for f in files
                  if (ROOT / f).is_file() and "__pycache__" not in f and not f.endswith(".pyc"))


def _clean_env(venv: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP", "VIRTUAL_ENV")
           and not k.startswith("__PYVENV")}
    env["VIRTUAL_ENV"] = str(venv)
    env["PATH"] = str(venv / "bin") + os.pathsep + env.get("PATH", "")
    env["PYTHONNOUSERSITE"] = "1"
    env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"
    return env


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    work = tmp_path_factory.mktemp("wheel")
    src = work / "src"
    shutil.copytree(ROOT, src, ignore=_NOT_COPIED, symlinks=True)
    out = work / "dist"
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--no-index",
          "-q", "-w", out, src], cwd=work)
    wheels = sorted(out.glob("shieldbench-*.whl"))
    assert len(wheels) == 1, f"expected one shieldbench wheel in {out}, found {os.listdir(out)}"
    return wheels[0]


@pytest.fixture(scope="module")
def venv(wheel, tmp_path_factory) -> tuple[Path, dict[str, str], Path]:
    """A fresh virtual environment with the wheel installed; (venv, env, working directory)."""
    work = tmp_path_factory.mktemp("venv")
    venv = work / "venv"
    _run([sys.executable, "-m", "venv", "--system-site-packages", venv], cwd=work)
    env = _clean_env(venv)
    python = venv / "bin" / "python"
    # Install before the running environment is linked in, so pip sees no other shieldbench.
    _run([venv / "bin" / "pip", "install", "--no-deps", "--no-index", "--force-reinstall", "-q",
          wheel], cwd=work, env=env)
    site = Path(_run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                     cwd=work, env=env).stdout.strip())
    parent = [sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]]
    parent = [p for i, p in enumerate(parent) if p not in parent[:i] and Path(p) != site]
    # Sorted first among the .pth files, so the others below can import from those directories.
    (site / "00-shieldbench-test-parent-env.pth").write_text("".join(p + "\n" for p in parent))
    for pth in sorted(Path(parent[0]).glob("*.pth")) if parent else []:
        if not pth.name.startswith("__editable__") and not (site / pth.name).exists():
            shutil.copyfile(pth, site / pth.name)
    return venv, env, work


def test_wheel_holds_every_package_and_data_file(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    missing = [f for f in REQUIRED if f not in names]
    assert not missing, f"{wheel.name} lacks {missing}"
    tracked = _git_package_files()
    if tracked is not None:
        assert len(tracked) > 30, f"git ls-files found only {tracked} under {PACKAGES}"
        missing = [f for f in tracked if f not in names]
        assert not missing, (
            f"{wheel.name} lacks {len(missing)} file(s) git tracks under {PACKAGES} (a subpackage "
            f"without __init__.py, or a data file not covered by [tool.setuptools.package-data] in "
            f"pyproject.toml?): {missing}")
    assert not [n for n in names if n.startswith("tests/")], "the wheel must not ship tests/"


def test_installed_wheel_is_imported_not_the_checkout(venv):
    venv_dir, env, work = venv
    probe = (
        "import json, sys, importlib\n"
        f"mods = {list(PACKAGES)!r}\n"
        "files = {m: importlib.import_module(m).__file__ for m in mods}\n"
        "finders = [type(f).__module__ + '.' + getattr(f, '__name__', type(f).__name__)"
        " for f in sys.meta_path]\n"
        "print(json.dumps({'files': files, 'finders': finders, 'prefix': sys.prefix}))\n"
    )
    data = json.loads(_run([venv_dir / "bin" / "python", "-c", probe], cwd=work, env=env)
                      .stdout.strip().splitlines()[-1])
    site = Path(_run([venv_dir / "bin" / "python", "-c",
                      "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                     cwd=work, env=env).stdout.strip()).resolve()
    for mod, file in data["files"].items():
        path = Path(file).resolve()
        assert path.is_relative_to(site), (
            f"in the fresh venv `import {mod}` gave {path}, not the wheel's copy under {site}")
        assert not path.is_relative_to(ROOT), f"`import {mod}` leaked in from the checkout: {path}"
    assert not [f for f in data["finders"] if "__editable__" in f], (
        f"the editable install leaked into the fresh venv: {data['finders']}")


def test_installed_command_lists_scenes(venv):
    venv_dir, env, work = venv
    proc = _run([venv_dir / "bin" / "shieldbench", "scenes"], cwd=work, env=env)
    assert "one_iiwa" in proc.stdout, proc.stdout


def test_installed_command_runs_one_row(venv):
    venv_dir, env, work = venv
    out = work / "results"
    _run([venv_dir / "bin" / "shieldbench", "run", "--scene", "one_iiwa", "--shield", "braking",
          "--policy", "random", "--episodes", "2", "--seeds", "0", "--worlds", "2", "--out", out],
         cwd=work, env=env)
    table = out / "one_iiwa.csv"
    assert table.is_file(), f"no {table}; {out} holds {sorted(os.listdir(out)) if out.exists() else []}"
    with table.open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 1, f"expected one data row in {table}, found {len(rows)}: {rows}"
