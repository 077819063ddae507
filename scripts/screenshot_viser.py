"""Check `shieldbench play --viewer viser` in a real headless browser: a PNG screenshot that shows the robots.

    pip install -e '.[viz,browser]'          # viser, usd-core, playwright (the Python package only)
    apt-get install -y chromium              # Debian's Chromium at /usr/bin/chromium
    python scripts/screenshot_viser.py       # -> docs/img/play_viser.png
    python scripts/screenshot_viser.py --scene two_iiwas --policy bang_bang --out /tmp/two.png

What it does: runs `benchmark.play.play` (the code behind `shieldbench play`) with the viser viewer bound to
127.0.0.1 on a free port in a background thread. The play is held twice: once after the web server is up and
before the model reaches the viewer (the empty viewer is photographed: the baseline), and once after
`--at-step` steps of the episode have been logged (the scene). Headless Chromium (driven by the `playwright`
package, never `playwright install`: it uses the Chromium given by --chromium, WebGL in SwiftShader) opens the
page, waits until the canvas has rendered and stopped changing, and takes the screenshots. The check: a
meaningful fraction of the canvas (--min-fraction, default 2 %) differs from the empty viewer, and the scene is
not a uniform image. Every request the page makes to a host other than 127.0.0.1 is blocked and reported.
Exit code 0 when the check passes, 1 when it fails.
"""

from __future__ import annotations

import argparse
import dataclasses
import io
import socket
import sys
import tempfile
import threading
import time
from pathlib import Path
from urllib.parse import urlparse

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_POLICY = "ppo:" + str(ROOT / "results/policies/one_iiwa-single-braking-s0/policy.pt")
DEFAULT_OUT = ROOT / "docs/img/play_viser.png"
CHROMIUM = "/usr/bin/chromium"
HOST = "127.0.0.1"
# From above the table's corner, over the 1.2 m virtual walls of one_iiwa, towards the robots (m).
CAMERA = ((1.4, -1.4, 3.0), (-0.1, 0.0, 0.5))
# Headless Chromium on a closed network, as root: no sandbox, no network beyond the page, software WebGL.
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]


@dataclasses.dataclass
class Shot:
    out: Path
    scene_fraction: float  # of the canvas' pixels that differ between the empty viewer and the scene
    moved_fraction: float  # of the canvas' pixels that differ between the two photographed steps: the robots moving
    distinct_colours: int  # in the last screenshot's canvas
    width: int
    height: int
    steps: tuple  # of the episode, when each screenshot was taken
    blocked: list  # requests to other hosts, blocked
    ok: bool
    reason: str


def free_port(host: str = HOST) -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


class _Gate:
    """Hands control between the play thread and the browser: the play waits at a named hold until released."""

    def __init__(self, names):
        self.reached = {name: threading.Event() for name in names}
        self.release = {name: threading.Event() for name in names}
        self.error: BaseException | None = None
        self.done = threading.Event()

    def hold(self, name: str, timeout: float):
        self.reached[name].set()
        if not self.release[name].wait(timeout):
            raise TimeoutError(f"play: not released from {name!r} within {timeout} s")

    def wait(self, name: str, timeout: float):
        deadline = time.monotonic() + timeout
        while not self.reached[name].wait(0.2):
            if self.error is not None:
                raise RuntimeError(f"play failed before {name!r}: {self.error!r}") from self.error
            if self.done.is_set():
                raise RuntimeError(f"play ended before {name!r} (a collision ends the episode)")
            if time.monotonic() > deadline:
                raise TimeoutError(f"play did not reach {name!r} within {timeout} s")

    def free(self):
        for event in self.release.values():
            event.set()


def _pitch_yaw(position, target) -> tuple[float, float]:
    """Newton's camera angles (deg, z up) of a view from `position` towards `target`."""
    d = np.asarray(target, float) - np.asarray(position, float)
    return float(np.degrees(np.arctan2(d[2], np.hypot(d[0], d[1])))), float(np.degrees(np.arctan2(d[1], d[0])))


def _start_play(gate: _Gate, scene: str, shield: str, policy: str, seconds: float, steps: tuple, port: int,
                timeout: float, camera) -> threading.Thread:
    """`play.play(..., viewer="viser")` in a thread, its web viewer bound to 127.0.0.1:port, held before the model
    reaches the viewer ("server") and after each of `steps` ("step K")."""
    import newton.viewer as nv
    import warp as wp

    from benchmark import play

    base = nv.ViewerViser
    hold = 2 * timeout + 60  # the browser's waits at a hold: up to `timeout`, then screenshots

    class LoopbackViser(base):
        """Newton's web viewer bound to 127.0.0.1 (play binds every interface), held before the model arrives."""

        def __init__(self, **kwargs):
            super().__init__(host=HOST, **kwargs)

        def set_model(self, model, *args, **kwargs):
            gate.hold("server", hold)
            super().set_model(model, *args, **kwargs)
            if camera is not None:  # Newton's default looks from 10 m away, level: the walls hide the robot
                self.set_camera(wp.vec3(*camera[0]), *_pitch_yaw(*camera))

    def progress(k, n):
        if k in steps:
            gate.hold(f"step {k}", hold)

    def run():
        try:
            play.play(scene, shield, policy, "viser", None, seconds=seconds, port=port, progress=progress)
        except BaseException as err:  # reported by gate.wait in the main thread
            gate.error = err
        finally:
            gate.done.set()

    nv.ViewerViser = LoopbackViser  # play.make_viewer looks it up at call time; restored once it is made
    thread = threading.Thread(target=run, name="shieldbench-play", daemon=True)
    thread.start()
    try:
        gate.wait("server", timeout)
    finally:
        nv.ViewerViser = base
    return thread


def _canvas_rgb(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(np.int16)


# The 3D view alone: viser's panel and notifications, HTML drawn over the canvas, hidden while it is photographed.
_ONLY_CANVAS = "* { visibility: hidden !important; } canvas { visibility: visible !important; }"


def _settled_canvas(page, timeout: float, previous: np.ndarray | None = None, settle: float = 1.0,
                    blank_ok: bool = False) -> np.ndarray:
    """Screenshots of the 3D canvas (without the HTML above it) until two taken `settle` s apart are alike (and,
    given `previous`, differ from it, and, unless `blank_ok`, are not uniform), at most `timeout` s: WebGL in
    SwiftShader and the scene's messages take a while."""
    canvas = page.locator("canvas").first
    canvas.wait_for(state="visible", timeout=timeout * 1000)
    deadline = time.monotonic() + timeout
    last = None
    while True:
        time.sleep(settle)
        now = _canvas_rgb(canvas.screenshot(style=_ONLY_CANVAS))
        alike = last is not None and last.shape == now.shape and _fraction(last, now) < 1e-4
        fresh = previous is None or previous.shape != now.shape or _fraction(previous, now) > 1e-4
        if (alike and fresh and (blank_ok or now.std() > 0)) or time.monotonic() > deadline:
            return now
        last = now


def _dismiss_notifications(page):
    """Close viser's notifications ("Software WebGL rendering detected", ...): they cover the scene."""
    for button in page.locator(".mantine-Notification-root button").all():
        try:
            button.click(timeout=2000)
        except Exception:  # gone already
            pass


def _fraction(a: np.ndarray, b: np.ndarray, tol: int = 24) -> float:
    """Fraction of pixels whose colour differs by more than `tol` (of 255) in some channel."""
    if a.shape != b.shape:
        return 1.0
    return float((np.abs(a - b).max(axis=-1) > tol).mean())


def _save_small_png(png: bytes, out: Path):
    """The page's screenshot as a palette PNG (256 colours): about 100 KB at 1280 x 720."""
    from PIL import Image

    image = Image.open(io.BytesIO(png)).convert("RGB")
    out.parent.mkdir(parents=True, exist_ok=True)
    image.quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE).save(out, optimize=True)


def screenshot(out: Path = DEFAULT_OUT, scene: str = "one_iiwa", shield: str = "braking", policy: str = DEFAULT_POLICY,
               seconds: float = 1.0, steps: tuple = (3, 10), width: int = 1280, height: int = 720,
               chromium: str = CHROMIUM, timeout: float = 120.0, min_scene: float = 0.02, min_moved: float = 0.001,
               camera=CAMERA) -> Shot:
    """Play an episode in the viser viewer, photograph it in headless Chromium before the model arrives and after
    each of two `steps`, save the last screenshot to `out` and check it: the scene covers at least `min_scene` of
    the canvas (pixels that differ from the empty viewer) and the robots, the only things that move, at least
    `min_moved` (pixels that differ between the two steps)."""
    from playwright.sync_api import sync_playwright

    if not Path(chromium).exists():
        raise FileNotFoundError(f"no Chromium at {chromium} (apt-get install -y chromium)")
    steps = tuple(sorted(set(int(k) for k in steps)))
    if len(steps) != 2 or steps[0] < 1 or steps[1] > round(seconds * 10):
        raise ValueError(f"steps: two different steps in 1..{round(seconds * 10)} (0.1 s each), not {steps}")
    out = Path(out)
    port = free_port()
    gate = _Gate(["server", *(f"step {k}" for k in steps)])
    thread = _start_play(gate, scene, shield, policy, seconds, steps, port, timeout, camera)
    url = f"http://{HOST}:{port}/"
    blocked = []

    def only_loopback(route):
        if urlparse(route.request.url).hostname == HOST or route.request.url.startswith(("data:", "blob:")):
            route.continue_()
        else:
            blocked.append(route.request.url)
            route.abort()

    try:
        with tempfile.TemporaryDirectory(prefix="shieldbench-chromium-") as profile, sync_playwright() as pw:
            browser = pw.chromium.launch_persistent_context(
                profile, executable_path=chromium, headless=True, args=CHROMIUM_ARGS,
                viewport={"width": width, "height": height}, device_scale_factor=1)
            try:
                page = browser.pages[0] if browser.pages else browser.new_page()
                page.route("**/*", only_loopback)
                page.goto(url, wait_until="load", timeout=timeout * 1000)
                canvases = [_settled_canvas(page, timeout, blank_ok=True)]  # the viewer before the model arrives
                gate.release["server"].set()
                for k in steps:
                    gate.wait(f"step {k}", timeout)
                    _dismiss_notifications(page)
                    # the first: until the scene has arrived; the second: a while, the robots may stand still
                    canvases.append(_settled_canvas(page, timeout if k == steps[0] else 10.0, canvases[-1]))
                    png = page.screenshot(type="png")
                    gate.release[f"step {k}"].set()
            finally:
                browser.close()
    finally:
        gate.free()
        thread.join(timeout)
    if gate.error is not None:
        raise RuntimeError(f"play failed: {gate.error!r}") from gate.error
    _save_small_png(png, out)
    empty, first, last = canvases
    scene_fraction, moved = _fraction(empty, first), _fraction(first, last)
    colours = len(np.unique(last.reshape(-1, 3), axis=0))
    ok, reason = True, (f"{scene_fraction:.1%} of the canvas differs from the empty viewer, {moved:.2%} between "
                        f"steps {steps[0]} and {steps[1]} (the robots moving)")
    if last.std() == 0 or colours < 8:
        ok, reason = False, f"the scene is a uniform image ({colours} colours)"
    elif scene_fraction < min_scene:
        ok, reason = False, f"only {scene_fraction:.2%} of the canvas differs from the empty viewer (< {min_scene:.1%})"
    elif moved < min_moved:
        ok, reason = False, (f"only {moved:.3%} of the canvas differs between steps {steps[0]} and {steps[1]} "
                             f"(< {min_moved:.1%}): no robot seen moving")
    return Shot(out=out, scene_fraction=scene_fraction, moved_fraction=moved, distinct_colours=colours, width=width,
                height=height, steps=steps, blocked=blocked, ok=ok, reason=reason)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="the PNG (default %(default)s)")
    parser.add_argument("--scene", default="one_iiwa")
    parser.add_argument("--shield", default="braking")
    parser.add_argument("--policy", default=DEFAULT_POLICY, help="as `shieldbench play --policy` (default: "
                        "the committed agent trained behind the braking shield)")
    parser.add_argument("--seconds", type=float, default=1.0, help="episode length (s)")
    parser.add_argument("--steps", type=int, nargs=2, default=[3, 10], metavar=("K1", "K2"),
                        help="photograph after these steps (0.1 s each); the robots must move in between")
    parser.add_argument("--width", type=int, default=1280)
    parser.add_argument("--height", type=int, default=720)
    parser.add_argument("--chromium", default=CHROMIUM, help="the browser (default %(default)s)")
    parser.add_argument("--timeout", type=float, default=120.0, help="per wait (s)")
    parser.add_argument("--camera", type=float, nargs=6, metavar=("X", "Y", "Z", "TX", "TY", "TZ"),
                        default=[*CAMERA[0], *CAMERA[1]], help="camera position and target (m)")
    parser.add_argument("--min-scene", type=float, default=0.02,
                        help="least fraction of the canvas that must differ from the empty viewer")
    parser.add_argument("--min-moved", type=float, default=0.001,
                        help="least fraction of the canvas that must differ between the two steps")
    args = parser.parse_args(argv)
    shot = screenshot(args.out, args.scene, args.shield, args.policy, args.seconds, tuple(args.steps), args.width,
                      args.height, args.chromium, args.timeout, args.min_scene, args.min_moved,
                      (tuple(args.camera[:3]), tuple(args.camera[3:])))
    print(f"{'ok' if shot.ok else 'FAILED'}: {shot.reason}; {shot.distinct_colours} colours; "
          f"{shot.width}x{shot.height} -> {shot.out} ({shot.out.stat().st_size // 1024} KB)")
    if shot.blocked:
        print(f"blocked {len(shot.blocked)} requests to other hosts: {', '.join(sorted(set(shot.blocked))[:5])}")
    return 0 if shot.ok else 1


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    sys.exit(main())
