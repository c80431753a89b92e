"""User-facing errors and interruptions.

Anything a user can get wrong (a bad parameter, a missing file, a checkpoint that does not fit an
environment) raises :class:`FlatplayError` with one sentence that names the culprit. The command line
catches it and prints ``flatplay: error: <message>`` with exit status 2, never a traceback.

An interruption is Ctrl-C (``KeyboardInterrupt``, exit status 130) or, inside
:func:`sigterm_as_interrupt`, SIGTERM (:class:`Terminated`, exit status 143): both unwind the same
way, so whatever a run saved step by step stays resumable.
"""

from __future__ import annotations

import argparse
import signal
import threading
from contextlib import contextmanager
from typing import Iterator


class FlatplayError(Exception):
    """A user mistake, reported as one clear line."""


class ConfigError(FlatplayError, ValueError):
    """A parameter has a value it cannot take; the message names the parameter."""


def check(condition: bool, message: str, exc: type[FlatplayError] = ConfigError) -> None:
    """Raise ``exc(message)`` unless ``condition`` holds."""
    if not condition:
        raise exc(message)


class OneLineArgumentParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` whose usage errors (a missing argument, an unknown option, a value
    of the wrong type) are a one-line :class:`ConfigError` instead of the usage text and exit 2, so
    the command line prints them as every other mistake (``flatplay CMD: error: ...``)."""

    def error(self, message: str):
        raise ConfigError(f"{message} (see {self.prog} --help)")


# lines of jsonargparse's parse errors that say nothing about the mistake itself
_ARGUMENT_NOISE = ("Does not validate against any of the Union subtypes", "Subtypes:", "Errors:", "Given value type:",
                   "Given value:", "Expected a <class 'NoneType'>", "tip: For details", "Expected a path but")


def argument_error_line(message: str) -> str:
    """A (jsonargparse) parse error, often many lines, as one line: the key and the innermost problems
    (used by ``flatplay train`` and ``flatplay compare``)."""
    lines = [ln.strip().lstrip("- ").strip() for ln in str(message).strip().splitlines()]
    text = " ".join(ln for ln in lines if ln and not ln.startswith(_ARGUMENT_NOISE)) or "invalid arguments"
    return text if len(text) <= 400 else text[:397] + "..."


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C's KeyboardInterrupt (see :func:`sigterm_as_interrupt`)."""


def exit_status(interrupt: KeyboardInterrupt) -> int:
    """The shell's status for an interruption: 143 (128 + SIGTERM) or 130 (128 + SIGINT)."""
    return 128 + (signal.SIGTERM if isinstance(interrupt, Terminated) else signal.SIGINT)


def signal_name(interrupt: KeyboardInterrupt) -> str:
    return "SIGTERM" if isinstance(interrupt, Terminated) else "Ctrl-C"


@contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises :class:`Terminated` (a KeyboardInterrupt) instead of ending
    the process silently. Only the main thread can own signal handlers; elsewhere this does nothing.
    The previous handler is restored afterwards."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def raise_terminated(signum, frame):
        raise Terminated()

    previous = signal.signal(signal.SIGTERM, raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous if previous is not None else signal.SIG_DFL)
