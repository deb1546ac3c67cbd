"""replay.html: the sampled scene against the log, and the page in headless Chromium.

The browser tests drive Chromium over its DevTools pipe (``--remote-debugging-pipe``,
file descriptors 3 and 4: no port, no websocket library), take screenshots at two
replay times and check that the canvas is drawn, that the arm moved, and that the
page made no request other than loading its own file. They skip only when no
Chromium is installed (Debian: ``apt-get install chromium``; elsewhere set
``ELBOWROOM_CHROMIUM`` to the browser's path).

:class:`Browser` and :func:`short_run` are imported by ``test_report_html.py``.
"""

from __future__ import annotations

import base64
import contextlib
import io
import json
import os
import re
import select
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import elbowroom as er
from elbowroom.errors import InputError
from elbowroom.report.replay import ReplaySource, replay_data, replay_html, write_replay
from elbowroom.scenario.run import RunResult, run_scenario
from elbowroom.scene.proximity import ArmGeometry
from elbowroom.sim.log import SimLog

# ---------------------------------------------------------------- the browser
FLAGS = (
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-default-apps",
    "--disable-extensions",
    "--mute-audio",
    "--hide-scrollbars",
    # a host name the page might ask for resolves nowhere: nothing leaves the machine
    "--host-resolver-rules=MAP * ~NOTFOUND",
    "--remote-debugging-pipe",
)
LOCAL_SCHEMES = ("file:", "data:", "about:", "blob:")


def find_chromium() -> str | None:
    """``$ELBOWROOM_CHROMIUM``, else chromium / google-chrome on the PATH."""
    env = os.environ.get("ELBOWROOM_CHROMIUM")
    if env:
        return env
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        path = shutil.which(name)
        if path:
            return path
    return None


CHROMIUM = find_chromium()
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None or sys.platform == "win32",
    reason="Chromium not found (Debian: apt-get install chromium; or set ELBOWROOM_CHROMIUM), "
    "or not a POSIX system (the DevTools pipe uses fds 3 and 4): "
    "the headless-browser checks of the HTML pages are skipped",
)


class Browser:
    """Headless Chromium, one page, driven by DevTools protocol messages over a pipe."""

    def __init__(self, exe: str, width: int = 1200, height: int = 800, timeout: float = 30.0):
        self.timeout = timeout
        self._profile = tempfile.TemporaryDirectory(prefix="elbowroom-chromium-")
        to_child, self._w = os.pipe()
        self._r, from_child = os.pipe()

        import fcntl

        def plumb() -> None:  # the browser reads fd 3 and writes fd 4
            a = fcntl.fcntl(to_child, fcntl.F_DUPFD, 10)  # out of the way of 3 and 4 first
            b = fcntl.fcntl(from_child, fcntl.F_DUPFD, 10)
            os.dup2(a, 3)
            os.dup2(b, 4)

        self.proc = subprocess.Popen(
            [exe, *FLAGS, f"--user-data-dir={self._profile.name}", "about:blank"],
            preexec_fn=plumb,
            pass_fds=(3, 4),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        os.close(to_child)
        os.close(from_child)
        self._buf = b""
        self._id = 0
        self.events: list[dict[str, Any]] = []
        target = self.call("Target.createTarget", {"url": "about:blank"})["targetId"]
        attached = self.call("Target.attachToTarget", {"targetId": target, "flatten": True})
        self.session: str = attached["sessionId"]
        for method in ("Network.enable", "Page.enable", "Runtime.enable", "Log.enable"):
            self.call(method, session=True)
        self.resize(width, height)

    def call(
        self, method: str, params: dict[str, Any] | None = None, session: bool = False
    ) -> dict[str, Any]:
        """Send one command and wait for its answer (events meanwhile go to :attr:`events`)."""
        self._id += 1
        msg: dict[str, Any] = {"id": self._id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = self.session
        os.write(self._w, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + self.timeout
        while True:
            while b"\0" in self._buf:
                raw, self._buf = self._buf.split(b"\0", 1)
                answer = json.loads(raw)
                if answer.get("id") == self._id:
                    if "error" in answer:
                        raise RuntimeError(f"{method}: {answer['error']}")
                    result: dict[str, Any] = answer.get("result", {})
                    return result
                self.events.append(answer)
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self._r], [], [], left)[0]:
                raise TimeoutError(f"Chromium did not answer {method} in {self.timeout} s")
            chunk = os.read(self._r, 1 << 20)
            if not chunk:
                raise RuntimeError("Chromium closed the DevTools pipe")
            self._buf += chunk

    def resize(self, width: int, height: int) -> None:
        self.call(
            "Emulation.setDeviceMetricsOverride",
            {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False},
            session=True,
        )

    def open(self, path: Path, fragment: str = "") -> None:
        """Load a local file (events are cleared first) and wait for it to be complete."""
        self.call("Page.navigate", {"url": "about:blank"}, session=True)  # a new fragment
        self.wait("location.href === 'about:blank'")  # alone would not reload the page
        self.events.clear()
        url = path.resolve().as_uri() + (f"#{fragment}" if fragment else "")
        self.call("Page.navigate", {"url": url}, session=True)
        self.wait("document.readyState === 'complete'")

    def eval(self, expr: str, context: int | None = None) -> Any:
        params: dict[str, Any] = {"expression": expr, "returnByValue": True}
        if context is not None:
            params["contextId"] = context
        r = self.call("Runtime.evaluate", params, session=True)
        if "exceptionDetails" in r:
            raise RuntimeError(f"{expr}: {r['exceptionDetails']}")
        return r["result"].get("value")

    def wait(self, expr: str, timeout: float = 10.0, context: int | None = None) -> None:
        end = time.monotonic() + timeout
        while not self.eval(f"!!({expr})", context):
            if time.monotonic() > end:
                raise TimeoutError(expr)
            time.sleep(0.05)

    def frame_context(self, url_part: str, timeout: float = 10.0) -> int:
        """The JavaScript context id of the (i)frame whose document URL contains ``url_part``."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            tree = self.call("Page.getFrameTree", session=True)["frameTree"]
            frames = [c["frame"] for c in tree.get("childFrames", [])]
            ids = {f["id"] for f in frames if url_part in f.get("url", "")}
            for e in self.events:
                if e.get("method") == "Runtime.executionContextCreated":
                    ctx = e["params"]["context"]
                    aux = ctx.get("auxData", {})
                    if aux.get("frameId") in ids and aux.get("isDefault"):
                        return int(ctx["id"])
            self.eval("0")  # let events arrive
            time.sleep(0.05)
        raise TimeoutError(f"no frame with {url_part!r}")

    def screenshot(self, path: Path | None = None, clip: dict[str, float] | None = None) -> bytes:
        params: dict[str, Any] = {"format": "png"}
        if clip is not None:
            params["clip"] = {**clip, "scale": 1}
        data = base64.b64decode(self.call("Page.captureScreenshot", params, session=True)["data"])
        if path is not None:
            path.write_bytes(data)
        return data

    def requests(self) -> list[str]:
        """URLs of every request the page (and its same-process frames) made since :meth:`open`."""
        return [
            e["params"]["request"]["url"]
            for e in self.events
            if e.get("method") == "Network.requestWillBeSent"
        ]

    def errors(self) -> list[str]:
        """Uncaught exceptions and console errors since :meth:`open`."""
        out = []
        for e in self.events:
            if e.get("method") == "Runtime.exceptionThrown":
                out.append(json.dumps(e["params"]["exceptionDetails"])[:600])
            elif e.get("method") == "Log.entryAdded" and e["params"]["entry"]["level"] == "error":
                out.append(str(e["params"]["entry"].get("text", ""))[:600])
        return out

    def close(self) -> None:
        with contextlib.suppress(RuntimeError, TimeoutError, OSError):
            self.call("Browser.close")
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        os.close(self._w)
        os.close(self._r)
        self._profile.cleanup()


def non_local(urls: list[str]) -> list[str]:
    return [u[:120] for u in urls if not u.startswith(LOCAL_SCHEMES)]


def pixels(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)


def changed(a: np.ndarray, b: np.ndarray, tol: int = 24) -> float:
    """Fraction of pixels whose colour differs by more than ``tol`` in some channel."""
    return float((np.abs(a - b).max(axis=2) > tol).mean())


def colour_count(img: np.ndarray, rgb: tuple[int, int, int], tol: int = 40) -> int:
    return int((np.abs(img - np.array(rgb)).max(axis=2) <= tol).sum())


def rect(b: Browser, selector: str, context: int | None = None) -> dict[str, float]:
    """The element's box in page coordinates [CSS px] (what screenshot clips take)."""
    r = b.eval(
        f"(() => {{const r = document.querySelector({selector!r}).getBoundingClientRect();"
        "return {x: r.x + scrollX, y: r.y + scrollY, width: r.width, height: r.height};})()",
        context,
    )
    return {k: float(v) for k, v in r.items()}


# -------------------------------------------------------------------- the run
# The seed's motion 4.7 times faster: speed-and-separation monitoring would (rightly) stop
# it short of the ball, so it is off here, where the page must show the arm pushed away.
SHORT = (
    "trajectory[0].duration=1.5",
    "sim.duration=1.5",
    "control.period=0.002",
    "emergency.ssm=false",
)
T_EARLY, T_LATE = 0.1, 0.7  # before the arm nears the ball, and while it is pushed away


def short_run(out: Path) -> RunResult:
    """The seed scenario compressed to 1.5 s on the ideal plant: three variants, ~1 s."""
    return run_scenario("seed", out, plant="ideal", overrides=SHORT, progress=False, figures=False)


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> RunResult:
    return short_run(tmp_path_factory.mktemp("replay-run"))


@pytest.fixture(scope="module")
def page(run: RunResult) -> Path:
    return write_replay(run, run.out_dir)


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    assert CHROMIUM is not None
    b = Browser(CHROMIUM)
    yield b
    b.close()


def decode(blob: str, *shape: int) -> np.ndarray:
    return np.frombuffer(base64.b64decode(blob), dtype="<f4").reshape(*shape)


# ------------------------------------------------------------ without browser
def test_replay_data_follows_the_log(run: RunResult) -> None:
    data = replay_data(run, fps=30.0)
    assert [v["name"] for v in data["variants"]] == ["A", "B", "C"]
    assert data["duration"] == pytest.approx(run.runs["A"].log.t[-1], abs=1e-6)
    v = data["variants"][1]
    log, setup = run.runs["B"].log, run.runs["B"].setup
    F, k, m = v["frames"], len(v["radius"]), len(v["obstacles"])
    assert int(log.t[-1] * 30) + 1 <= F <= int(log.t[-1] * 30) + 2  # 30 frames/s and the last row
    t = decode(v["t"], F)
    assert t[0] == 0.0 and np.all(np.diff(t) > 0) and t[-1] == pytest.approx(log.t[-1])
    np.testing.assert_allclose(np.diff(t)[:-1], 1 / 30, atol=log.period)
    caps = decode(v["caps"], F, k, 6)
    d = decode(v["d"], F, m)
    force = decode(v["force"], F, m, 3)
    pa, po = decode(v["pa"], F, m, 3), decode(v["po"], F, m, 3)
    ref = decode(v["ref"], F, 3)
    geo = ArmGeometry(setup.robot)
    assert v["force_source"] == "log" and v["obstacles"][0]["kind"] == "sphere"
    for i in (0, F // 2, F - 1):
        row = int(np.argmin(np.abs(log.t - t[i])))
        A, B, _ = geo.capsules_world(log.q[row])
        np.testing.assert_allclose(caps[i, :, :3], A, atol=1e-6)
        np.testing.assert_allclose(caps[i, :, 3:], B, atol=1e-6)
        assert d[i, 0] == pytest.approx(log.d[row, 0], abs=1e-6)
        # F_j = f_v(d_j) n_j: the logged magnitude, along the obstacle-to-arm normal
        assert np.linalg.norm(force[i, 0]) == pytest.approx(log.f_v[row, 0], rel=1e-5, abs=1e-5)
        gap = pa[i, 0] - po[i, 0]
        assert np.linalg.norm(gap) == pytest.approx(d[i, 0], abs=1e-5)
        if log.f_v[row, 0] > 0:
            cos = force[i, 0] @ gap / (np.linalg.norm(force[i, 0]) * np.linalg.norm(gap))
            assert cos == pytest.approx(1.0, abs=1e-5)
        np.testing.assert_allclose(ref[i], log.x_d[row, :3, 3], atol=1e-6)
    assert data["force_peak"] == pytest.approx(np.max(log.f_v), rel=0.05)
    assert data["force_scale"] > 0


def test_replay_page_is_one_offline_file(run: RunResult, page: Path) -> None:
    text = page.read_text()
    assert page.name == "replay.html" and page.parent == run.out_dir
    assert 20_000 < len(text) < 250_000  # 3 variants x 1.5 s at 30 frames/s
    assert not re.search(r"https?://", text)
    assert not re.search(r"<(link|iframe|img)\b|\bsrc\s*=|\bhref\s*=", text)
    assert not re.search(r"\b(fetch|XMLHttpRequest|WebSocket|importScripts)\b|import\(", text)
    assert "<title>seed</title>" in text
    # the scene is inline JSON; nothing in it can close the script element
    blob = re.search(r'id="scene-data">(.*?)</script>', text, re.S)
    assert blob is not None and json.loads(blob.group(1))["version"] == er.__version__


def synthetic_log(robot: er.Robot, obstacles: tuple[er.Obstacle, ...], T: int = 40) -> SimLog:
    """A log built by hand: the arm swinging joint 1 by 0.6 rad in T steps of 10 ms."""
    log = SimLog.allocate(T, robot.n, 0.01, k=len(obstacles), kc=1)
    log.steps = T
    q0 = np.array([0.0, 0.5, 0.0, -1.2, 0.0, 1.0, 0.0])
    s = np.linspace(0.0, 1.0, T)[:, None]
    log.q = q0 + s * np.array([0.6, 0, 0, 0, 0, 0, 0])
    log.dq = np.zeros((T, robot.n))
    log.x_d[:] = robot.fk(q0)
    log.finalize(robot, obstacles)
    return log


def test_write_replay_from_hand_made_logs(tmp_path: Path) -> None:
    robot = er.load_robot("seed7")
    rng = np.random.default_rng(1)
    obstacles = (
        er.Obstacle(er.Box([0.45, 0.25, 0.35], [0.05, 0.03, 0.08]), name="box"),
        er.Obstacle(
            er.Capsule([0.3, -0.3, 0.5], [0.4, -0.3, 0.55], 0.03),
            er.ConstantVelocity([0.0, 0.1, 0.0]),
            name="bar",
        ),
        er.Obstacle(er.PointCloud(rng.uniform(0.25, 0.3, (5000, 3))), name="cloud"),
    )
    log = synthetic_log(robot, obstacles)
    law = er.Avoidance(K=6.0, d_safe=0.3, d_lim=0.01)
    src = ReplaySource(log, robot, obstacles, law)
    path = write_replay({"hand": src}, tmp_path / "out", fps=20, title="<hand>", view=(30, 20))
    assert path == tmp_path / "out" / "replay.html"
    text = path.read_text()
    assert "<title>&lt;hand&gt;</title>" in text
    data = replay_data(src, fps=20)
    (v,) = data["variants"]
    assert v["name"] == "run" and [o["kind"] for o in v["obstacles"]] == ["box", "capsule", "cloud"]
    assert v["obstacles"][2]["count"] == 3000  # clouds are subsampled for the page
    # kc != k: the controller saw one cloud, so the arrows follow the law on the true distances
    assert v["force_source"] == "law"
    F = v["frames"]
    d = decode(v["d"], F, 3)
    force = decode(v["force"], F, 3, 3)
    np.testing.assert_allclose(d[-1], log.d[-1], atol=1e-6)
    expected = law.K * (1 / np.clip(d, law.d_lim, None) - 1 / law.d_safe)
    expected = np.where(d >= law.d_safe, 0.0, expected)
    np.testing.assert_allclose(np.linalg.norm(force, axis=2), expected, rtol=1e-4, atol=1e-4)
    offset = decode(v["offset"], F, 3, 3)
    assert offset[-1, 1, 1] == pytest.approx(0.1 * log.t[-1], abs=1e-6)  # the bar moved
    blob = re.search(r'id="scene-data">(.*?)</script>', text, re.S)
    assert blob is not None and json.loads(blob.group(1))["view"] == [30.0, 20.0]
    assert -180.0 <= data["view"][0] < 180.0 and data["view"][1] == 25.0  # chosen by itself


def test_replay_inputs_are_checked(run: RunResult, tmp_path: Path) -> None:
    one = run.runs["A"]
    assert replay_html(one).startswith("<!doctype html>")
    with pytest.raises(InputError, match="fps"):
        replay_data(run, fps=0)
    with pytest.raises(InputError, match="runs"):
        replay_data({})
    with pytest.raises(InputError, match="VariantRun or a ReplaySource"):
        replay_data({"x": 3})
    empty = SimLog.allocate(0, 7, 0.01)
    with pytest.raises(InputError, match="no logged step"):
        write_replay(ReplaySource(empty, one.setup.robot), tmp_path / "r.html")


# --------------------------------------------------------------- in Chromium
@needs_chromium
def test_replay_in_chromium(
    page: Path, browser: Browser, tmp_path_factory: pytest.TempPathFactory
) -> None:
    shots = tmp_path_factory.mktemp("replay-screenshots")
    b = browser
    b.resize(1200, 800)
    b.open(page, f"t={T_EARLY}")
    b.wait("window.replay && window.replay.ready")
    assert b.eval("replay.variants") == ["A", "B", "C"]
    assert b.eval("document.querySelectorAll('#views canvas').length") == 3
    assert b.eval("replay.time()") == pytest.approx(T_EARLY)
    views = rect(b, "#views")
    assert views["width"] > 1000 and views["height"] > 400

    full_early = pixels(b.screenshot(shots / "replay_early.png", views))
    b.eval(f"replay.setTime({T_LATE})")
    full_late = pixels(b.screenshot(shots / "replay_late.png", views))
    info = b.eval("replay.info()")
    off = {
        k: False
        for k in ("arm", "obstacles", "distance", "force", "path", "trail", "ground", "hud")
    }
    b.eval(f"replay.setLayers({json.dumps(off)})")
    blank = pixels(b.screenshot(shots / "background.png", views))
    b.eval("replay.setLayers({arm: true})")
    arm_late = pixels(b.screenshot(shots / "arm_late.png", views))
    b.eval(f"replay.setTime({T_EARLY})")
    arm_early = pixels(b.screenshot(shots / "arm_early.png", views))

    # the canvas is drawn: arm, obstacle, floor, labels over the background gradient
    assert changed(full_early, blank) > 0.05
    packed = (
        (full_early[..., 0].astype(np.int32) << 16) | (full_early[..., 1] << 8) | full_early[..., 2]
    )
    assert np.unique(packed).size > 500  # shading, not flat fills
    # the arm alone covers part of the view, and it moved between the two times
    assert changed(arm_early, blank) > 0.02
    assert changed(arm_early, arm_late) > 0.01
    # the ball (orange) is drawn; at T_LATE every variant pushes the arm: force arrows (purple)
    assert colour_count(full_late, (232, 119, 34), tol=60) > 300
    assert all(info[n]["forces"] == 1 and info[n]["ftot"] > 1.0 for n in "ABC")
    assert colour_count(full_late, (142, 36, 170)) > 150
    assert colour_count(full_early, (142, 36, 170)) < 20
    assert all(info[n]["arm"] == 4 and info[n]["obstacles"] == 1 for n in "ABC")
    # nothing but the page's own file was loaded, and the script raised nothing
    assert non_local(b.requests()) == []
    assert b.requests() == [page.resolve().as_uri()]  # the fragment is not sent
    assert b.errors() == []
    print(f"replay screenshots: {shots}")


@needs_chromium
def test_replay_controls_in_chromium(page: Path, browser: Browser) -> None:
    b = browser
    b.resize(900, 600)
    b.open(page)  # opened plainly, it plays
    b.wait("window.replay && window.replay.ready")
    b.wait("replay.time() > 0.05", timeout=5)
    assert b.eval("replay.playing()") or b.eval("replay.time()") == pytest.approx(1.498)
    b.open(page, "variant=B&autoplay=0")
    b.wait("window.replay && window.replay.ready")
    assert b.eval("document.querySelectorAll('#views canvas').length") == 1
    assert b.eval("document.getElementById('mode').value") == "B"
    assert b.eval("replay.time()") == 0.0 and not b.eval("replay.playing()")
    b.eval("document.getElementById('play').click()")
    time.sleep(0.4)
    assert b.eval("replay.playing()") and b.eval("replay.time()") > 0.05
    b.eval("document.getElementById('play').click()")
    assert not b.eval("replay.playing()")
    b.eval(
        "(() => {const s = document.getElementById('slider'); s.value = 500;"
        "s.dispatchEvent(new Event('input'));})()"
    )
    assert b.eval("replay.time()") == pytest.approx(0.75, abs=0.01)
    assert "0.75 / 1.50 s" in b.eval("document.getElementById('clock').textContent")
    b.eval("replay.setMode('*')")
    assert b.eval("document.querySelectorAll('#views canvas').length") == 3
    b.eval("replay.setView({az: 90, el: 60, zoom: 1.5})")
    b.eval("document.getElementById('reset').click()")
    b.eval("document.querySelector('#layers input[data-l=force]').click()")
    assert b.eval("replay.info().B.forces") == 0
    assert non_local(b.requests()) == [] and b.errors() == []


@needs_chromium
def test_the_request_check_sees_requests(browser: Browser, tmp_path: Path) -> None:
    """Control: a page that asks for a remote image is caught (the name resolves nowhere)."""
    bad = tmp_path / "bad.html"
    bad.write_text("<!doctype html><img src='http://elbowroom.invalid/x.png'>")
    browser.open(bad)
    time.sleep(0.3)
    assert non_local(browser.requests()) == ["http://elbowroom.invalid/x.png"]
