"""Command-line interface of stewart-uq: parse arguments into overrides of a study specification, call the library.

Nothing in the library imports this package.  Each command reads ``--config`` (a study file, see
``docs/study-file.md``) with :func:`stewart_uq.study.load_study`, its flags given as overrides (a flag beats the
file, which beats the default), and calls one function of :mod:`stewart_uq.workflow` or
:func:`stewart_uq.reproduction.reproduce`.
"""

from __future__ import annotations

import sys
import warnings
from collections.abc import Sequence
from typing import Any

from .commands import build_parser, join_negative_values

__all__ = ["build_parser", "main"]


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``stewart-uq`` console script; returns the exit code.

    Exit codes: 0 success, 2 a usage or input error (a one-line message on stderr, no traceback), 130
    interrupted (the finished chunks are kept: the same command resumes).
    """
    from ..runner import CheckpointError

    args_in = join_negative_values(list(sys.argv[1:] if argv is None else argv))
    parser = build_parser()
    args = parser.parse_args(args_in)
    name = f"stewart-uq {args.command}"

    def one_line(message: Any, category: Any, filename: str, lineno: int, file: Any = None, line: Any = None) -> None:
        print(f"{name}: warning: {message}", file=sys.stderr)

    try:
        with warnings.catch_warnings():
            warnings.showwarning = one_line  # a warning is one line for a CLI user, not a source location
            return int(args.func(args))
    except KeyboardInterrupt as exc:
        saved, total = getattr(exc, "saved", None), getattr(exc, "total", None)
        what = (f"{saved} of {total} chunks saved; " if saved is not None and total is not None else
                f"{saved} chunks saved; " if saved is not None else "finished chunks are saved; ")
        print(f"{name}: interrupted; {what}rerun the same command to resume", file=sys.stderr)
        return 130
    except (ValueError, TypeError, FileNotFoundError, CheckpointError) as exc:
        print(f"{name}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the output piped into a program that stopped reading (| head)
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as exc:  # a folder that is a file, not writable, a full disk, ...
        text = str(exc) if exc.strerror is None or exc.filename is None else f"{exc.filename}: {exc.strerror}"
        print(f"{name}: error: {text}", file=sys.stderr)
        return 2
    except MemoryError:
        print(f"{name}: error: out of memory; use fewer samples per chunk (--chunk-size) or fewer samples",
              file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
