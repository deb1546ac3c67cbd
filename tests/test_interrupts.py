"""Ctrl-C anywhere: one line, exit 130 (the script's entry point, every command)."""

from __future__ import annotations

import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest


def interrupt(args: list[str], delay: float) -> tuple[int, str]:
    """Start ``python -m elbowroom ARGS``, SIGINT it after ``delay`` [s]: (exit code, stderr)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "elbowroom", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    return proc.returncode, err


@pytest.fixture(scope="module")
def robots_s() -> float:
    """``elbowroom robots`` uninterrupted, its wall time on this machine [s]."""
    start = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "elbowroom", "robots"], capture_output=True)
    assert r.returncode == 0, r.stderr
    return time.monotonic() - start


@pytest.mark.parametrize("fraction", [0.15, 0.45, 0.75])
def test_an_interrupt_while_loading_is_one_line(fraction: float, robots_s: float) -> None:
    """Loading takes most of a command's first second or seconds (Pinocchio, MuJoCo,
    numba): any moment of it, including one inside an extension's initialisation, reads
    the same. The moments are fractions of the command's own uninterrupted time, so they
    fall inside the loading on a fast machine as on a slow one."""
    code, err = interrupt(["robots"], fraction * robots_s)
    if code == 0:  # loaded and finished before the interrupt (a late one): nothing to check
        assert fraction > 0.5, err
        return
    assert code == 130, err
    assert err.strip().splitlines() in (
        ["elbowroom: interrupted while starting; nothing was written"],
        ["elbowroom: interrupted"],
    ), err


def _stored_rows(out: Path) -> int:
    """Rows the sweep in ``out`` has stored so far (0 before its store exists)."""
    from elbowroom.errors import ElbowroomError
    from elbowroom.sweep.store import RESULTS_FILE, ResultStore

    if not (out / RESULTS_FILE).exists():
        return 0
    try:
        with ResultStore.read(out) as store:
            return len(store.rows())
    except (ElbowroomError, sqlite3.Error):  # being created: not readable yet
        return 0


def test_an_interrupted_sweep_says_how_to_continue(tmp_path: Path) -> None:
    """Interrupted once a run is stored and more are to come, on any machine's speed."""
    out = tmp_path / "sweep"
    args = ["sweep", "run", "smoke", "--n", "6", "--workers", "1", "--out", str(out)]
    proc = subprocess.Popen(
        [sys.executable, "-m", "elbowroom", *args, "--controllers", "none,A"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    end = time.monotonic() + 240.0
    while _stored_rows(out) == 0 and proc.poll() is None and time.monotonic() < end:
        time.sleep(0.1)
    stored = _stored_rows(out)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    assert 1 <= stored < 12, (stored, err)
    assert proc.returncode == 130, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("elbowroom: interrupted; the runs that finished are stored in")
    assert lines[0].endswith("the same command with --resume continues"), err
    assert 1 <= _stored_rows(out) < 12


def test_an_interrupt_inside_a_finalizer_is_not_lost(tmp_path: Path) -> None:
    """Python drops a KeyboardInterrupt raised in ``__del__`` ("Exception ignored"); the
    entry point's hook sends it again so the program still stops."""
    script = tmp_path / "finalizer.py"
    script.write_text(
        textwrap.dedent(
            """
            import os, signal, sys, time
            from elbowroom import entry

            signal.signal(signal.SIGINT, entry._Flag())
            entry._resend_dropped_interrupts()

            class Slow:
                def __del__(self):
                    os.kill(os.getpid(), signal.SIGINT)
                    end = time.monotonic() + 0.2
                    while time.monotonic() < end:
                        pass

            obj = Slow()
            try:
                del obj
                time.sleep(5)
                print("not interrupted")
            except KeyboardInterrupt:
                print("interrupted after the finalizer")
            """
        )
    )
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=60)
    assert done.stdout.strip() == "interrupted after the finalizer", done.stdout + done.stderr
    assert "Exception ignored" not in done.stderr, done.stderr


@pytest.mark.parametrize("swallowed", [False, True])
def test_an_interrupt_inside_an_extensions_exec_is_still_exit_130(
    tmp_path: Path, swallowed: bool
) -> None:
    """An interrupt inside code an extension runs through ``PyRun_String`` (pybind11's
    ``exec``) marks the interpreter to die by SIGINT at shutdown (exit status -2), even
    after the one line was printed, or after a command that caught it went on to finish.
    The entry point ends the process itself: 130 with the line, or the command's own
    status. Run with ``-m`` as ``python -m elbowroom`` is: a script's ``SystemExit``
    takes another path out of the interpreter, which does not look at the mark."""
    script = tmp_path / "exec_interrupt.py"
    script.write_text(
        textwrap.dedent(
            f"""
            import ctypes, os, signal, sys
            from elbowroom import cli, entry

            def command():
                run = ctypes.pythonapi.PyRun_String
                run.restype = ctypes.py_object
                run.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.py_object, ctypes.py_object]
                try:
                    run(b"import os, signal, time\\nos.kill(os.getpid(), signal.SIGINT)\\n"
                        b"time.sleep(5)", 257, {{}}, {{}})
                except KeyboardInterrupt:
                    if not {swallowed}:
                        raise
                raise SystemExit(0)

            cli.main = command
            entry.main()
            """
        )
    )
    done = subprocess.run(
        [sys.executable, "-m", "exec_interrupt"],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=tmp_path,
    )
    if swallowed:
        assert done.returncode == 0, done.stderr
    else:
        assert done.returncode == 130, done.stderr
        assert done.stderr.strip().splitlines() == ["elbowroom: interrupted"], done.stderr


_ENDED = """
import atexit, signal, sys
import elbowroom.cli
def fake():
    atexit.register(lambda: print("at exit:", signal.getsignal(signal.SIGINT) == signal.SIG_IGN))
    print("done")
elbowroom.cli.main = fake
from elbowroom.entry import main
main()
"""


def test_an_interrupt_after_the_command_has_ended_is_ignored() -> None:
    """Once the command has said what it did, SIGINT is ignored for the shutdown: an
    interrupt there ended a completed run by SIGINT (status -2, no line), 1 time in 12
    when sent in the last half second of a short run."""
    r = subprocess.run([sys.executable, "-c", _ENDED], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["done", "at", "exit:", "True"], r.stdout
