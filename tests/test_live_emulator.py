"""`elbowroom live` against the emulated robot in its own process: a short run, the
kill behaviours, bad input (refused before anything starts, so run in the test's
process). Behaviour is asserted (exit codes, lines, valid folders, the hold rule),
never timings: this may run on a loaded machine."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("zmq", reason="pyzmq (the 'online' extra) is not installed")

from elbowroom.live.link import ZmqRobot, free_ports
from elbowroom.live.record import HELD_LOST
from incli import run_cli


def cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "elbowroom.cli", *args],
        capture_output=True,
        text=True,
        timeout=300,
    )


def start_runner(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "elbowroom.cli", "live", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def start_emulator(state: int, command: int) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [
            *(sys.executable, "-m", "elbowroom.live.emulator", "seed"),
            *("--state-port", str(state), "--command-port", str(command)),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def wait_for_line(proc: subprocess.Popen[str], text: str) -> list[str]:
    """The process's stderr lines up to the one containing ``text``."""
    assert proc.stderr is not None
    lines = []
    while True:
        line = proc.stderr.readline()
        assert line, f"ended before {text!r}: {lines}"
        lines.append(line.rstrip())
        if text in line:
            return lines


def assert_valid_folder(out: Path, partial: bool) -> dict:
    from elbowroom.report.regenerate import read_logs

    metrics = json.loads((out / "metrics.json").read_text())
    assert ("partial" in metrics) == partial
    assert (out / "scenario.toml").is_file()
    assert not list(out.glob(".*"))  # no lock file, no temporary file left
    logs, variants = read_logs(out)
    assert not variants and logs["run"].steps == metrics["steps"] > 0
    with np.load(out / "timeseries.npz") as z:
        assert z["live/held"].shape == (metrics["steps"],)
    return metrics


def test_a_short_run_writes_the_run_folder_and_its_bag(tmp_path: Path) -> None:
    import importlib.util
    import math

    out, bag = tmp_path / "live", tmp_path / "bag"
    with_bag = importlib.util.find_spec("rosbags") is not None
    # --give-up 5: a test worker beside this one may starve the robot's process for more
    # than the default 0.1 s; the runner holds the robot meanwhile and the run goes on.
    args = ["live", "seed", "--duration", "1.5", "--no-figures", "--give-up", "5"]
    if with_bag:
        args += ["--bag", str(bag)]
    began = time.time()
    r = cli(*args, "--out", str(out))
    assert r.returncode == 0, r.stderr
    metrics = assert_valid_folder(out, partial=False)
    live = metrics["live"]
    assert live["periods"] == 1500 and live["executed"] + live["skipped"] == 1500
    assert metrics["variant"] == "A" and metrics["collisions"] == 0
    for key in ("wake_late_p50_s", "wake_late_p99_s", "wake_late_max_s", "missed", "slipped"):
        assert live[key] is not None
    assert "lateness: p50" in r.stdout and "missed" in r.stdout and "load average" in r.stdout
    if not with_bag:
        return
    from test_bag import TYPES, read_bag

    assert f"bag: {bag}" in r.stdout
    types, messages, meta = read_bag(bag)
    assert types == {f"/{suffix}": t for suffix, t in TYPES.items()}  # one run: root topics
    with np.load(out / "timeseries.npz") as z:
        t, q = z["t"], z["q"]
    rows = np.arange(0, len(t), 2)  # joint states every 2 ms
    # The bag is in time order; the log's rows are in the order they ran, and a state
    # that came late answers its own period again, one period before the row that was
    # predicted while it was awaited (runner, step 2): compare in time order.
    rows = rows[np.argsort(t[rows], kind="stable")]
    joints = messages["/joint_states"]
    assert len(joints) == math.ceil(len(t) / 2) == len(rows)
    stamps = np.array([s for s, _ in joints]) * 1e-9
    # stamped with the wall clock of the run: run time 0 when the runner started it
    assert began < stamps[0] < began + 60
    np.testing.assert_allclose(stamps - stamps[0], t[rows] - t[0], rtol=0, atol=1e-6)
    positions = np.array([m.position for _, m in joints])
    np.testing.assert_allclose(positions, q[rows], rtol=2e-7, atol=1e-7)  # npz: float32
    assert meta["message_count"] == sum(len(m) for m in messages.values())


def test_killing_the_spawned_robot_stops_the_runner_with_one_line(tmp_path: Path) -> None:
    out = tmp_path / "live"
    runner = start_runner("seed", "--duration", "30", "--no-figures", "--out", str(out))
    head = wait_for_line(runner, "running")
    pid = int(next(ln for ln in head if "process" in ln).split("process ")[1].split(",")[0])
    time.sleep(0.5)
    os.kill(pid, signal.SIGKILL)
    _, err = runner.communicate(timeout=120)
    assert runner.returncode == 1, err
    stopped = [ln for ln in err.splitlines() if "stopped early" in ln]
    assert len(stopped) == 1 and "state stopped arriving" in stopped[0]
    assert "process ended" in stopped[0]
    metrics = assert_valid_folder(out, partial=True)
    assert "stopped arriving" in metrics["partial"]


def test_killing_a_robot_it_connected_to_holds_then_stops(tmp_path: Path) -> None:
    state, command = free_ports(2)
    robot = start_emulator(state, command)
    out = tmp_path / "live"
    try:
        runner = start_runner(
            "seed", "--robot", f"{state},{command}", "--duration", "30", "--no-figures",
            "--out", str(out),
        )  # fmt: skip
        wait_for_line(runner, "running")
        time.sleep(0.5)
        robot.kill()
        _, err = runner.communicate(timeout=120)
    finally:
        robot.kill()
        robot.wait()
    assert runner.returncode == 1, err
    assert sum("stopped early" in ln for ln in err.splitlines()) == 1
    assert_valid_folder(out, partial=True)
    with np.load(out / "timeseries.npz") as z:
        held, robot_t = z["live/held"], z["live/robot_t"]
    last_fresh = int(np.flatnonzero(np.diff(robot_t) > 0)[-1]) + 1
    # the final hold (a loaded machine may have held before: the state was late then)
    assert held[-1] == HELD_LOST
    start = len(held) - int(np.argmin(held[::-1] == HELD_LOST))
    # no new state after row last_fresh: held from the third period without one
    assert start <= last_fresh + 3


def test_killing_the_runner_makes_the_robot_hold(tmp_path: Path) -> None:
    state, command = free_ports(2)
    robot = start_emulator(state, command)
    watch = ZmqRobot(state, command)  # a second subscriber to the robot's states
    seen = []
    try:
        runner = start_runner(
            "seed", "--robot", f"{state},{command}", "--duration", "30", "--no-figures",
            "--out", str(tmp_path / "live"),
        )  # fmt: skip
        wait_for_line(runner, "running")
        time.sleep(0.5)
        # Read until a state shows the robot commanded (the link keeps order, so nothing
        # from before the run, when the robot was braked, can follow it), then kill.
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            if watch.wait(0.05) and watch.read_state() is not None:
                fb = watch.feedback()
                if fb is not None and fb.since_command < 3 and not fb.held:
                    break
        else:
            raise AssertionError("the robot never reported a command from the runner")
        runner.kill()
        runner.wait()
        end = time.monotonic() + 3.0
        while time.monotonic() < end:
            if watch.wait(0.05) and watch.read_state() is not None:
                fb = watch.feedback()
                assert fb is not None
                seen.append((fb.since_command, fb.held))
    finally:
        watch.pub.close(0)
        watch.sub.close(0)
        watch.ctx.term()
        robot.kill()
        robot.wait()
    assert any(held for _, held in seen), seen[-5:]
    # the rule: the robot holds in the third cycle without a command, which the next
    # state (4 cycles after the last command) reports
    assert all(held == (since >= 4) for since, held in seen), seen


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["nosuchscenario"], "unknown scenario 'nosuchscenario'"),
        (["seed", "--period", "0"], "--period: must be in"),
        (["seed", "--period", "5"], "--period: must be in"),
        (["seed", "--duration", "-1"], "--duration: must be > 0"),
        (["seed", "--robot", "12"], "--robot: expected STATE_PORT,COMMAND_PORT"),
        (["seed", "--variant", "Z"], "unknown variant 'Z'"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(args: list[str], message: str, tmp_path: Path) -> None:
    r = run_cli("live", *args, "--no-figures", "--out", str(tmp_path / "x"))
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("elbowroom: error: ") and message in lines[0]
    assert not (tmp_path / "x").exists()


def test_a_port_in_use_is_one_line(tmp_path: Path) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        for flag in ("--port", "--listen"):
            r = run_cli("live", "seed", flag, str(port), "--no-figures", "--out", str(tmp_path))
            assert r.returncode == 2, r.stderr
            lines = r.stderr.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith(f"elbowroom: error: {flag}: is in use")
            assert lines[0].endswith(f"got {port}")


def test_a_malformed_replay_message_is_one_line(tmp_path: Path) -> None:
    from elbowroom.live.messages import encode_obstacle, to_line

    good = to_line(encode_obstacle("ball", "sphere", [0.5, 0, 0.5], 0.1, radius=0.05))
    bad = good.replace('"radius": 0.05', '"radius": -1')
    path = tmp_path / "streams.jsonl"
    path.write_text(good + "\n" + bad + "\n")
    r = run_cli("live", "seed", "--replay", str(path), "--no-figures", "--out", str(tmp_path / "x"))
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "streams.jsonl:2: obstacle.radius: must be > 0" in lines[0]


@pytest.mark.parametrize("group", [True, False])
def test_ctrl_c_keeps_the_run_so_far_with_one_line(tmp_path: Path, group: bool) -> None:
    """Ctrl-C in a terminal signals the runner and the robot process it started (the
    process group); ``kill -INT`` the runner alone. Either way: the robot is sent its
    hold, one line, exit 130, the folder valid and marked partial."""
    out = tmp_path / "live"
    args = ["live", "seed", "--duration", "30", "--no-figures", "--give-up", "5"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "elbowroom", *args, "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    head = wait_for_line(proc, "running")
    time.sleep(1.0)
    if group:
        os.killpg(proc.pid, signal.SIGINT)
    else:
        proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    lines = [*head, *err.strip().splitlines()]
    assert proc.returncode == 130, lines
    assert "Traceback" not in err, err
    assert lines[-1] == f"elbowroom: interrupted; {out} keeps the run so far", lines
    metrics = assert_valid_folder(out, partial=True)
    assert metrics["partial"].startswith("interrupted")
    # Some rows kept, the run cut short: how many the second before the signal gave
    # depends on the machine's load (437 with the suite running on both cores).
    assert 0 < metrics["steps"] < 29000
