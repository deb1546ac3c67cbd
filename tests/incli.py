"""``elbowroom ARGS`` run in the test's own process: the exit code, stdout and stderr as a
``subprocess.CompletedProcess``, without the 2-3 s of a new interpreter importing the
stack each time. Tests about processes (signals, the console script, spawned robots)
start real ones instead."""

from __future__ import annotations

import contextlib
import io
import subprocess
import sys
from pathlib import Path


def run_cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    """``elbowroom ARGS`` through ``elbowroom.cli.main``, as ``python -m elbowroom.cli``
    would run it (exit 0 when the command returns)."""
    from elbowroom.cli import main

    out, err = io.StringIO(), io.StringIO()
    argv = sys.argv
    sys.argv = ["elbowroom", *args]
    code: int | str | None = 0
    try:
        with (
            contextlib.chdir(cwd or Path.cwd()),
            contextlib.redirect_stdout(out),
            contextlib.redirect_stderr(err),
        ):
            try:
                main()
            except SystemExit as exc:
                code = exc.code
    finally:
        sys.argv = argv
    if code is None:
        code = 0
    elif not isinstance(code, int):
        err.write(f"{code}\n")
        code = 1
    return subprocess.CompletedProcess(["elbowroom", *args], code, out.getvalue(), err.getvalue())
