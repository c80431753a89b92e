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
import os
import signal
import sys
import threading
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator


class FlatplayError(Exception):
    """A user mistake, reported as one clear line."""


class ConfigError(FlatplayError, ValueError):
    """A parameter has a value it cannot take; the message names the parameter."""


def check(condition: bool, message: str, exc: type[FlatplayError] = ConfigError) -> None:
    """Raise ``exc(message)`` unless ``condition`` holds."""
    if not condition:
        raise exc(message)


def check_input(path: str | os.PathLike, what: str, want: str = "file",
                exc: type[FlatplayError] = FlatplayError) -> Path:
    """``path`` if it is an existing ``want`` (``"file"`` or ``"folder"``), else one line that says
    which it is not: ``"<what> 'P' does not exist"``, ``"... is a folder, not a file"``, ``"... is a
    file, not a folder"`` (a regular file given as a run directory is not "missing")."""
    if want not in ("file", "folder"):
        raise ValueError(f"want must be 'file' or 'folder', got {want!r}")
    target = Path(path)
    text = repr(os.fspath(path))
    if not os.path.lexists(target) or not target.exists():
        raise exc(f"{what} {text} does not exist")
    if want == "file" and target.is_dir():
        raise exc(f"{what} {text} is a folder, not a file")
    if want == "file" and not target.is_file():
        raise exc(f"{what} {text} is not a regular file")
    if want == "folder" and not target.is_dir():
        raise exc(f"{what} {text} is a file, not a folder")
    return target


def config_file_args(argv: list[str]) -> list[str]:
    """The values of every ``--config FILE`` / ``--config=FILE`` (and ``-c FILE``) in ``argv``."""
    paths = [a.split("=", 1)[1] for a in argv if a.startswith("--config=")]
    return paths + [argv[i + 1] for i, a in enumerate(argv[:-1]) if a in ("--config", "-c")]


def check_config_file(path: str | os.PathLike, what: str = "--config", holds: str | None = None) -> object:
    """The YAML data of config file ``path``, or one line naming it: a folder, a file that cannot be
    read, text that is not UTF-8 (e.g. UTF-16), invalid YAML (with line and column), or, with
    ``holds`` (the keys it should have, for the message), anything but a mapping. A missing file is
    left to the caller (jsonargparse reads a value that names no file as inline YAML)."""
    import yaml  # here: flatplay.errors is imported by every --help path

    target = Path(path)
    if target.is_dir():
        raise ConfigError(f"{what} {path}: is a folder, not a config file")
    try:
        text = target.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"{what} {path}: not UTF-8 text (save the file as UTF-8)") from None
    except OSError as e:
        raise ConfigError(f"{what} {path}: cannot be read ({e.strerror or e})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise ConfigError(f"{what} {path}: not valid YAML ({problem}{where})") from None
    if holds is not None and not isinstance(data, dict):
        raise ConfigError(f"{what} {path} must hold a YAML mapping ({holds}), "
                          f"got {'nothing' if data is None else type(data).__name__}")
    return data


def check_config_files(argv: list[str], holds: str | None = None) -> None:
    """:func:`check_config_file` for each ``--config FILE`` of ``argv`` that names a file, before a
    parser reads it (jsonargparse would spread the problem over lines or raise a traceback)."""
    for path in config_file_args(argv):
        if Path(path).exists():
            check_config_file(path, "--config", holds)


class OneLineArgumentParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` whose usage errors (a missing argument, an unknown option, a value
    of the wrong type) are a one-line :class:`ConfigError` instead of the usage text and exit 2, so
    the command line prints them as every other mistake (``flatplay CMD: error: ...``)."""

    def error(self, message: str):
        raise ConfigError(f"{message} (see {self.prog} --help)")


def script_main(prog: str, body: Callable[[list[str] | None], int], argv: list[str] | None = None) -> int:
    """Run a script's ``body(argv)``; bad input (a :class:`FlatplayError`) is one line on stderr,
    ``PROG: error: <message>``, and exit status 2 (the scripts' ``main``)."""
    try:
        return body(argv)
    except FlatplayError as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        return 2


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
