"""The ``elbowroom`` script's entry point, and where every Ctrl-C ends.

Loading the command line imports Pinocchio, MuJoCo and numba, which takes a few
seconds. An interrupt at any moment, while loading or in any command, is one line
on stderr and exit status 130:

- while loading: ``elbowroom: interrupted while starting; nothing was written``. An
  interrupt that lands inside an extension module's initialisation can surface as an
  ``ImportError`` rather than a ``KeyboardInterrupt``; the interrupt is recorded by
  the signal handler, so that case reads the same;
- in a command that says what it kept (``run``, ``sweep run``), that command's line
  (:class:`~elbowroom.errors.Interrupted`);
- anywhere else (the command-line framework turns the interrupt into a silent exit
  130): ``elbowroom: interrupted``.

Python runs a signal handler in whatever code is executing, and a
``KeyboardInterrupt`` raised inside a finalizer (``__del__``, a weakref callback;
numba's compiler has several) is printed as "Exception ignored" and dropped. Such an
interrupt is sent again a moment later, from a helper thread, so that it reaches the
program rather than being lost.

Once an interrupt has been seen, the process ends through :func:`_end` (exit
handlers, flushed streams, ``os._exit``) rather than the interpreter's shutdown,
which can re-raise the signal and turn exit status 130, or a run that completed
despite the interrupt, into death by SIGINT. Once the command has ended, SIGINT is
ignored: an interrupt during the shutdown has nothing left to stop.
"""

from __future__ import annotations

import atexit
import os
import signal
import sys
import threading
from types import FrameType
from typing import Any, NoReturn

__all__ = ["main"]

STATUS = 130  # 128 + SIGINT, what a shell reports for a process ended by Ctrl-C


class _Flag:
    """Set by the SIGINT handler, which then raises ``KeyboardInterrupt`` as Python's
    default handler does."""

    def __init__(self) -> None:
        self.raised = False

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        self.raised = True
        raise KeyboardInterrupt


def _resend_dropped_interrupts() -> None:
    """Install an unraisable-exception hook that sends a dropped interrupt again."""
    previous = sys.unraisablehook

    def hook(unraisable: Any) -> None:
        if unraisable.exc_type is not None and issubclass(unraisable.exc_type, KeyboardInterrupt):
            pid = os.getpid()
            threading.Timer(0.01, os.kill, (pid, signal.SIGINT)).start()
            return
        previous(unraisable)

    sys.unraisablehook = hook


def main() -> None:
    """Load the command line and run it."""
    flag = _Flag()
    try:
        signal.signal(signal.SIGINT, flag)
    except ValueError:  # not the main thread (embedded): keep the handler there is
        pass
    else:
        _resend_dropped_interrupts()
    try:
        from elbowroom.cli import main as cli_main
        from elbowroom.errors import Interrupted
    except BaseException:
        if not flag.raised:
            raise
        print("elbowroom: interrupted while starting; nothing was written", file=sys.stderr)
        _end(STATUS)
    try:
        cli_main()
        code: Any = 0
    except Interrupted as exc:
        print(exc.line, file=sys.stderr)
        code = STATUS
    except SystemExit as exc:
        code = exc.code
        if code == STATUS and flag.raised:
            print("elbowroom: interrupted", file=sys.stderr)
    except BaseException:
        # KeyboardInterrupt, or what an interrupt inside an extension's code became
        if not flag.raised:
            raise
        print("elbowroom: interrupted", file=sys.stderr)
        code = STATUS
    _ignore_interrupts(flag)
    if flag.raised:
        _end(code)
    raise SystemExit(code)


def _ignore_interrupts(flag: _Flag) -> None:
    """From here the command has ended and said what it did: an interrupt now (the
    interpreter's shutdown takes a moment) has nothing left to stop, and would end the
    process by SIGINT, with no line and status -2, after a run that completed. One that
    lands before the handler is replaced only counts as seen."""
    for _ in range(3):
        try:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            return
        except KeyboardInterrupt:
            flag.raised = True
        except ValueError:  # not the main thread (embedded): the handler is not ours
            return


def _end(code: Any) -> NoReturn:
    """End the process after an interrupt, with ``code`` as :class:`SystemExit` would.

    An interrupt that fell inside code an extension runs through the interpreter's
    ``PyRun_*`` calls (pybind11's ``exec``) marks the process for death by SIGINT at
    shutdown, whatever happened after it; the exit status would read ``-2`` with the
    one line already printed. So, once an interrupt has been seen, the exit handlers
    run and the streams are flushed here, and the process ends without that shutdown.
    """
    if code is None:
        code = 0
    elif not isinstance(code, int):
        print(code, file=sys.stderr)
        code = 1
    atexit._run_exitfuncs()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
