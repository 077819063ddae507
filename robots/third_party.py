"""Robot descriptions shipped by other Python packages, sanitised into shieldbench's cache folder.

The installed package stays untouched: the copy lives in `<cache>/<robot>/`, where `<cache>` is
`$SHIELDBENCH_CACHE_DIR`, else `$XDG_CACHE_HOME/shieldbench`, else `~/.cache/shieldbench`. Sanitising:
- numeric lists (`xyz`, `rpy`, `scale`, ...) written with commas, e.g. armar 1.1.0's
  `rpy="1.5707963, 1.3089969 1.5707963"`, which Newton's importer cannot read, get spaces instead;
- mesh file names (`package://<pkg>/...` or relative to the source URDF) become absolute paths, so that the
  copy loads from anywhere without a ROS package resolver.
The copy is regenerated whenever its content would differ, so an updated package or sanitiser never leaves a
stale file behind.
"""

from __future__ import annotations

import importlib.util
import os
import re
import tempfile
from pathlib import Path

CACHE_ENV = "SHIELDBENCH_CACHE_DIR"

# Attributes that URDF defines as space-separated numbers.
_NUMERIC_ATTRS = ("xyz", "rpy", "scale", "size", "rgba")
_NUMERIC_ATTR_RE = re.compile(r'\b(' + "|".join(_NUMERIC_ATTRS) + r')="([^"]*)"')
_FILENAME_RE = re.compile(r'\bfilename="([^"]*)"')


def cache_dir() -> Path:
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base).expanduser() / "shieldbench"


def package_dir(package: str) -> Path:
    spec = importlib.util.find_spec(package)
    if spec is None or not spec.submodule_search_locations:
        raise ValueError(f"the Python package {package!r} is not installed")
    return Path(next(iter(spec.submodule_search_locations))).resolve()


def _absolute_filename(filename: str, source_dir: Path) -> str:
    if filename.startswith("package://"):
        package, _, rest = filename[len("package://"):].partition("/")
        path = package_dir(package) / rest
    elif "://" in filename or Path(filename).is_absolute():
        return filename
    else:
        path = source_dir / filename
    if not path.is_file():
        raise ValueError(f"mesh {filename!r} resolves to {path}, which does not exist")
    return str(path)


def sanitise_urdf_text(text: str, source_dir: Path) -> str:
    text = _NUMERIC_ATTR_RE.sub(lambda m: f'{m[1]}="{" ".join(m[2].replace(",", " ").split())}"', text)
    return _FILENAME_RE.sub(lambda m: f'filename="{_absolute_filename(m[1], source_dir)}"', text)


def sanitised_copy(package: str, relative_path: str, robot: str, cache: Path | None = None) -> Path:
    """Path of the sanitised copy of `<package dir>/<relative_path>` in `<cache>/<robot>/`, written if needed."""
    source = package_dir(package) / relative_path
    if not source.is_file():
        raise ValueError(f"{package} has no file {relative_path!r} (looked for {source})")
    text = sanitise_urdf_text(source.read_text(encoding="utf-8"), source.parent)
    folder = (cache or cache_dir()) / robot
    target = folder / source.name
    if target.is_file() and target.read_text(encoding="utf-8") == text:
        return target
    folder.mkdir(parents=True, exist_ok=True)
    # Write then rename, so that parallel processes never read a half-written file.
    with tempfile.NamedTemporaryFile("w", encoding="utf-8", dir=folder, suffix=".tmp", delete=False) as f:
        f.write(text)
    os.replace(f.name, target)
    return target
