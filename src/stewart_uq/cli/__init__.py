"""Command-line interface of stewart-uq: parse arguments into overrides of a study specification, call the library.

Nothing in the library imports this package.  Each command reads ``--config`` (a study file, see
``docs/study-file.md``) with :func:`stewart_uq.study.load_study`, its flags given as overrides (a flag beats the
file, which beats the default), and calls one function of :mod:`stewart_uq.workflow` or
:func:`stewart_uq.reproduction.reproduce`.
"""

from __future__ import annotations

import signal
import sys
import warnings
from collections.abc import Sequence
from typing import TYPE_CHECKING, TextIO

if TYPE_CHECKING:
    import argparse
    from types import FrameType

#: Set by the first Ctrl-C (SIGINT): whatever exception the interrupt then causes (it may land inside an
#: import or a library's cleanup and surface as another error), the command ends with one line and code 130.
_INTERRUPTED: list[bool] = []


def _on_sigint(signum: int, frame: FrameType | None) -> None:
    _INTERRUPTED.append(True)
    raise KeyboardInterrupt


_default_unraisable = sys.unraisablehook


def _on_unraisable(hook: sys.UnraisableHookArgs) -> None:
    # the interrupt landed in a callback that cannot raise (a weakref or __del__ callback prints "Exception
    # ignored" and carries on): deliver it again, so that it stops the command as any Ctrl-C does
    if _INTERRUPTED and isinstance(hook.exc_value, KeyboardInterrupt):
        import os
        import threading
        import time

        def again() -> None:  # from another thread: the handler then runs outside the callback
            time.sleep(0.01)
            os.kill(os.getpid(), signal.SIGINT)

        threading.Thread(target=again, daemon=True).start()
        return
    _default_unraisable(hook)


if signal.getsignal(signal.SIGINT) is signal.default_int_handler:  # not when embedded with a handler of its own
    signal.signal(signal.SIGINT, _on_sigint)
    sys.unraisablehook = _on_unraisable

__all__ = ["build_parser", "console_main", "main"]


def console_main() -> int:
    """The ``stewart-uq`` console script: :func:`main`, then a late Ctrl-C no longer changes the exit code."""
    code = main()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the work is done: shutting down is not interrupted
    return code


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``stewart-uq`` (see :mod:`stewart_uq.cli.commands`)."""
    from .commands import build_parser as build

    return build()


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``stewart-uq`` console script; returns the exit code.

    Exit codes: 0 success, 2 a usage or input error (a one-line message on stderr, no traceback), 130
    interrupted (the finished chunks are kept: the same command resumes).
    """
    _INTERRUPTED.clear()
    name = "stewart-uq"
    try:  # the library is imported here, inside the interrupt handling
        from .commands import build_parser as build
        from .commands import join_negative_values

        args = build().parse_args(join_negative_values(list(sys.argv[1:] if argv is None else argv)))
    except KeyboardInterrupt:
        print(f"{name}: interrupted", file=sys.stderr)
        return 130
    except BaseException as exc:
        if _INTERRUPTED and not isinstance(exc, SystemExit):
            print(f"{name}: interrupted", file=sys.stderr)
            return 130
        raise
    name = f"stewart-uq {args.command}"

    def one_line(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                 file: TextIO | None = None, line: str | None = None) -> None:
        print(f"{name}: warning: {message}", file=sys.stderr)

    def interrupted(exc: BaseException | None) -> int:
        saved, total = getattr(exc, "saved", None), getattr(exc, "total", None)
        what = (f"{saved} of {total} chunks saved; " if saved is not None and total is not None else
                f"{saved} chunks saved; " if saved is not None else "finished chunks are saved; ")
        print(f"{name}: interrupted; {what}rerun the same command to resume", file=sys.stderr)
        return 130

    try:
        with warnings.catch_warnings():
            warnings.showwarning = one_line  # a warning is one line for a CLI user, not a source location
            code = int(args.func(args))
        if _INTERRUPTED:  # a Ctrl-C that a library swallowed: the run went on to its end
            print(f"{name}: interrupted (Ctrl-C), but the run had finished: every chunk is saved", file=sys.stderr)
            return 130
        return code
    except KeyboardInterrupt as exc:
        return interrupted(exc)
    except BaseException as exc:  # an interrupt that surfaced as another error
        if _INTERRUPTED and not isinstance(exc, SystemExit):
            return interrupted(None)
        return _error(name, exc)


def _error(name: str, exc: BaseException) -> int:
    """One line for a user's mistake (exit 2); anything else is a bug and keeps its traceback."""
    from ..runner import CheckpointError

    try:
        raise exc
    except SystemExit:
        raise
    except (ValueError, TypeError, FileNotFoundError, CheckpointError) as err:
        print(f"{name}: error: {err}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the output piped into a program that stopped reading (| head)
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as err:  # a folder that is a file, not writable, a full disk, ...
        text = str(err) if err.strerror is None or err.filename is None else f"{err.filename}: {err.strerror}"
        print(f"{name}: error: {text}", file=sys.stderr)
        return 2
    except MemoryError:
        print(f"{name}: error: out of memory; use fewer samples per chunk (--chunk-size) or fewer samples",
              file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(console_main())
