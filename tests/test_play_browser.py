"""`shieldbench play --viewer viser` in a real headless browser (issue 13): the web view shows the robots.

Slow (about 20 s on a CPU) and needs Chromium at /usr/bin/chromium, the `playwright` package and viser, so it is
left out of the default run (pyproject.toml: `-m "not slow"`) and skipped where any of them is missing:

    pip install -e '.[viz,browser]'; apt-get install -y chromium
    python -m pytest -m slow tests/test_play_browser.py
"""

import importlib.util
import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = ROOT / "scripts" / "screenshot_viser.py"
CHROMIUM = os.environ.get("SHIELDBENCH_CHROMIUM", "/usr/bin/chromium")


def _load_script():
    spec = importlib.util.spec_from_file_location("screenshot_viser", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclass looks its module up
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_viser_web_view_shows_the_robots(tmp_path):
    if not Path(CHROMIUM).exists():
        pytest.skip(f"no Chromium at {CHROMIUM} (apt-get install -y chromium, or set SHIELDBENCH_CHROMIUM)")
    pytest.importorskip("playwright.sync_api", reason="needs playwright: pip install 'shieldbench[browser]'")
    pytest.importorskip("viser", reason="needs viser: pip install 'shieldbench[viz]'")
    script = _load_script()
    out = tmp_path / "play_viser.png"
    shot = script.screenshot(out, chromium=CHROMIUM)
    assert shot.ok, shot.reason
    assert shot.scene_fraction > 0.05  # the table, walls and robot cover a quarter of the canvas
    assert shot.moved_fraction > 0.002  # the trained agent's arm moves between steps 3 and 10
    assert shot.blocked == []  # the page asked for nothing beyond 127.0.0.1
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size < 300_000
