"""One error path for the CLI: every failure a user can cause becomes one line and an exit code.

:func:`run_command` calls a sub-command's ``func(args)`` and maps what escapes it:

* :class:`~ccnord_usd.errors.InputError` -> exit 2, its message;
* :class:`~ccnord_usd.errors.CheckFailed` -> exit 1 (a check ran and failed);
* :class:`OSError` (read-only file system, full disk, a path under a regular file, permission,
  a path the file system cannot encode) -> exit 2, naming the path and the problem;
* USD errors (``pxr.Tf.ErrorException``) -> exit 2, the USD message on one line (tabs and
  newlines collapsed);
* :class:`BrokenPipeError` (``ccnord illuminants --json | head``) -> exit 0, nothing printed
  (the reader went away; standard output is pointed at ``/dev/null`` so the interpreter's
  final flush does not fail again);
* :class:`SystemExit` raised inside a command (a plug-in calling ``sys.exit(3)``) -> exit 2, one
  line: a plug-in does not choose ccnord's exit code;
* :class:`KeyboardInterrupt` -> exit 130; SIGTERM is raised as :class:`Terminated` (a
  KeyboardInterrupt, so the same clean-up runs) -> exit 143.

Anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import errno
import os
import re
import signal
import sys
from collections.abc import Callable, Sequence
from typing import Any

from ccnord_usd.errors import CheckFailed, InputError

#: Exit codes.
EXIT_CHECK_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143


def one_line(text: object) -> str:
    """``text`` as one line: runs of whitespace (tabs, newlines) become one space."""
    try:
        text = str(text)
    except Exception:  # a USD error about a non-UTF-8 file cannot even be printed
        text = f"{type(text).__name__} (message not decodable)"
    return " ".join(text.split())


def describe_os_error(exc: OSError) -> str:
    """``PATH: problem`` for an :class:`OSError` (the path shown with undecodable bytes escaped)."""
    reason = exc.strerror or (errno.errorcode.get(exc.errno, "") if exc.errno else "") or one_line(exc) or type(exc).__name__
    if exc.errno == errno.ENOSPC:
        reason = "no space left on the device (free some space and rerun; finished files are kept)"
    elif exc.errno == errno.EROFS:
        reason = "read-only file system"
    elif exc.errno == errno.ENOTDIR:
        reason = "a part of the path is a file, not a folder"
    paths = [p for p in (exc.filename, exc.filename2) if p is not None]
    if paths:
        shown = " -> ".join(_show_path(p) for p in paths)
        return f"{shown}: {reason}"
    return one_line(reason)


def _show_path(p: Any) -> str:
    if isinstance(p, bytes):
        return p.decode("utf-8", "backslashreplace")
    return str(p).encode("utf-8", "backslashreplace").decode("utf-8")


def _is_usd_error(exc: BaseException) -> bool:
    try:
        from pxr import Tf
    except ImportError:  # pragma: no cover - usd-core is a dependency
        return False
    return isinstance(exc, Tf.ErrorException)


def _usd_message(exc: BaseException) -> str:
    text = one_line(exc)
    # Tf.ErrorException text: "Error in 'fn' at line N in file F : 'message'" (one per error); keep the messages.
    text = re.sub(r"Error in '[^']*' at line \d+ in file \S+ : ", "", text)
    return text.strip() or type(exc).__name__


def _silence_stdout() -> None:
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # stdout without a descriptor (pytest capture)
        pass


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so the same clean-up (temporary files, worker pools) runs."""


def _on_sigterm(signum: int, frame: Any) -> None:
    raise Terminated()


def _install_sigterm() -> Any:
    try:
        return signal.signal(signal.SIGTERM, _on_sigterm)
    except (ValueError, OSError):  # not the main thread
        return None


def run_command(command: str, func: Callable[[Any], Any], args: Any, argv: Sequence[str] | None = None) -> int:
    """Run ``func(args)`` and turn every user-caused failure into one line on stderr and an exit code.

    SIGTERM is handled like SIGINT while the command runs (``finally`` blocks and temporary-file
    clean-up run; exit 143).  Commands that write a dataset folder hold its lock
    (:func:`ccnord_usd.lock.lock_for_command`; ``argv`` is the command line shown to a second writer).
    """
    prefix = f"ccnord {command}"
    previous = _install_sigterm()
    try:
        return _run(prefix, _locked(command, func, list(argv if argv is not None else sys.argv[1:])), args)
    finally:
        if previous is not None:
            try:
                signal.signal(signal.SIGTERM, previous)
            except (ValueError, OSError):
                pass


def _locked(command: str, func: Callable[[Any], Any], argv: list[str]) -> Callable[[Any], Any]:
    def call(args: Any) -> Any:
        from ccnord_usd.lock import lock_for_command

        with lock_for_command(command, args, argv):
            return func(args)

    return call


def _run(prefix: str, func: Callable[[Any], Any], args: Any) -> int:
    try:
        return int(func(args) or 0)
    except InputError as exc:
        print(f"{prefix}: error: {one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except CheckFailed as exc:
        print(f"{prefix}: {one_line(exc)}", file=sys.stderr)
        return EXIT_CHECK_FAILED
    except BrokenPipeError:
        _silence_stdout()
        return 0
    except Terminated:
        print(f"{prefix}: terminated (SIGTERM)", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print(f"{prefix}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as exc:
        print(f"{prefix}: error: {describe_os_error(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except UnicodeError as exc:  # a non-UTF-8 path reaching a library that needs UTF-8
        print(f"{prefix}: error: a file name or text is not valid UTF-8 ({one_line(exc)[:160]})", file=sys.stderr)
        return EXIT_BAD_INPUT
    except SystemExit as exc:
        print(f"{prefix}: error: a plug-in or library called sys.exit({exc.code!r}) during the command; stopped", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as exc:
        if _is_usd_error(exc):
            print(f"{prefix}: error: USD: {_usd_message(exc)}", file=sys.stderr)
            return EXIT_BAD_INPUT
        raise
