"""The ``flexmech`` command: a thin layer over the library.

Each command lives in its own module of this package and exposes ``register(subparsers)``, which
adds its parser and sets ``handler``: a function ``(args) -> (data, text)`` returning the JSON
payload and the human-readable text. ``main`` prints one or the other (``--json``) and turns every
:class:`~flexmech.errors.FlexmechError` into a one-line message with exit code 2.
"""

from __future__ import annotations

import _thread
import argparse
import contextlib
import errno
import importlib
import os
import signal
import sys
import threading
import warnings
from collections.abc import Sequence

from flexmech.errors import FlexmechError, FlexmechWarning

#: Command modules, in the order ``--help`` lists them.
COMMAND_MODULES = ("demo", "beam", "design", "study", "preset", "spinup", "sampling",
                   "fourbar", "simulate", "animate", "report")

EXIT_USAGE = 2
EXIT_INTERRUPTED, EXIT_TERMINATED = 130, 143      # 128 + SIGINT, 128 + SIGTERM


class _Terminated(BaseException):
    """SIGTERM, raised in the main thread so that every ``finally`` (a result set's staging
    folder, ...) runs before the command exits."""


def _terminate(signum, frame):
    raise _Terminated


@contextlib.contextmanager
def _command_signals():
    """For the command's duration: SIGTERM ends it through ``finally`` blocks (exit 143), and
    SIGXFSZ is ignored (as CPython already does at start-up) so that a write past ``ulimit
    -f`` fails with EFBIG instead of killing the process. Restored afterwards; a no-op outside
    the main thread."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {signal.SIGTERM: signal.signal(signal.SIGTERM, _terminate)}
    if hasattr(signal, "SIGXFSZ"):
        previous[signal.SIGXFSZ] = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def one_line(message: str) -> str:
    """``message`` with every unprintable character (newline, escape, ...) written as its escape,
    so that a message is one line of plain text whatever the input held."""
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii")
                   for c in message)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2, as for every bad input
        self.exit(EXIT_USAGE, f"{self.prog}: error: {one_line(message)}\n")


def build_parser() -> argparse.ArgumentParser:
    from flexmech import __version__

    parser = _Parser(prog="flexmech", description="Model, simulate and control planar "
                     "mechanisms with structurally flexible links (after Cho 1995).")
    parser.add_argument("--version", action="version", version=f"flexmech {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMAND_MODULES:
        importlib.import_module(f"flexmech.cli.{name}").register(sub)
    return parser


def _join_negative_numbers(argv: Sequence[str]) -> list[str]:
    """``--sample-time -1e-3`` -> ``--sample-time=-1e-3``: argparse takes a token like
    ``-1e-3`` (an exponent) for an option, so the range check would never see the value."""
    out: list[str] = []
    for token in argv:
        if out and out[-1].startswith("--") and "=" not in out[-1] and token.startswith("-"):
            try:
                float(token)
            except ValueError:
                pass
            else:
                out[-1] = f"{out[-1]}={token}"
                continue
        out.append(token)
    return out


#: The exception that ended the last interrupted or terminated :func:`main`, kept (with its
#: traceback, and so every object its frames hold) until :func:`command` leaves the process:
#: freeing the half-built LLVM objects of a compile that Ctrl-C cut short ran their
#: finalizers, which failed, and once crashed the process (SIGSEGV) after its message.
_INTERRUPTION: list[BaseException] = []


def command() -> None:
    """The ``flexmech`` executable: :func:`main`, then exit with its code.

    A Ctrl-C that lands inside Numba's compiler leaves half-built LLVM binding objects whose
    finalizers fail (Python reports each as an "Exception ignored ..." traceback) or crash, when
    the object is collected: while the interrupted run unwinds or at interpreter shutdown. The
    executable owns its process: it keeps the interruption's objects alive
    (:data:`_INTERRUPTION`) and holds such reports until the command's outcome is known; an
    interrupted or terminated run (its result sets complete or removed, its message printed)
    drops them and ends with ``os._exit``, which runs no finalizer; any other outcome prints
    them as Python would. A signal whose exception a callback from C swallowed is sent again.
    """
    _INTERRUPTION.clear()
    held: list[str] = []

    def hold(unraisable) -> None:
        # A Ctrl-C (or SIGTERM) that lands in a callback from C (LLVM notifying Numba's object
        # cache) is "ignored" there. A moment later (from another thread: signalled here, it
        # would be raised here and ignored again) mark it as arrived again, so that its handler
        # ends the run once control is back in Python, instead of the run finishing as if
        # nothing happened.
        for kind, signum in ((KeyboardInterrupt, signal.SIGINT), (_Terminated, signal.SIGTERM)):
            if unraisable.exc_type is not None and issubclass(unraisable.exc_type, kind):
                threading.Timer(0.01, _thread.interrupt_main, (signum,)).start()
                return
        held.append(_report(unraisable))

    python_hook, sys.unraisablehook = sys.unraisablehook, hold
    try:
        code = main()
    finally:
        sys.unraisablehook = python_hook
    if code in (EXIT_INTERRUPTED, EXIT_TERMINATED):
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.stderr.write("".join(held))
    sys.exit(code)


def _report(unraisable) -> str:
    """The text Python's own hook prints for an unraisable exception, made at once so that
    nothing being finalized is kept alive."""
    import traceback

    where = unraisable.err_msg or "Exception ignored in"
    head = f"{where}: {unraisable.object!r}\n" if unraisable.object is not None else f"{where}\n"
    return head + "".join(traceback.format_exception(
        unraisable.exc_type, unraisable.exc_value, unraisable.exc_traceback))


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(_join_negative_numbers(argv))
    args.argv = argv                            # for the result's provenance
    if not getattr(args, "handler", None):
        parser.print_help()
        return EXIT_USAGE
    from flexmech._environment import command_settings
    from flexmech._faults import test_hook

    try:
        with _command_signals(), command_settings(), \
                warnings.catch_warnings(record=True) as caught:
            # Expected conditions the library warns about (sampling slower than a modelled
            # resonance, as in the thesis' own 200 Hz) are notes of the result, not Python
            # warnings with a source line.
            warnings.simplefilter("always", FlexmechWarning)
            test_hook("setup")
            data, text = args.handler(args)
        notes = list(dict.fromkeys(str(w.message) for w in caught
                                   if issubclass(w.category, FlexmechWarning)))
        for w in caught:
            if not issubclass(w.category, FlexmechWarning):
                warnings.showwarning(w.message, w.category, w.filename, w.lineno)
        if notes:
            if isinstance(data, dict):
                data = {**data, "notes": list(dict.fromkeys(data.get("notes", []) + notes))}
            text = text + "\n" + "\n".join(f"note: {note}" for note in notes)
    except FlexmechError as exc:
        print(f"flexmech {args.command}: error: {one_line(str(exc))}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt as exc:
        _INTERRUPTION[:] = [exc]
        print(f"flexmech {args.command}: interrupted (nothing half-written)", file=sys.stderr)
        return EXIT_INTERRUPTED
    except _Terminated as exc:
        _INTERRUPTION[:] = [exc]
        print(f"flexmech {args.command}: terminated (nothing half-written)", file=sys.stderr)
        return EXIT_TERMINATED
    except Exception as exc:  # an internal fault: say so in one line unless debugging
        if os.environ.get("FLEXMECH_DEBUG"):
            raise
        if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EFBIG):
            print(f"flexmech {args.command}: error: {_no_space_message(exc)}", file=sys.stderr)
            return EXIT_USAGE

        print(f"flexmech {args.command}: internal error: {type(exc).__name__}: "
              f"{one_line(str(exc))} "
              "(set FLEXMECH_DEBUG=1 for the traceback and please report it)", file=sys.stderr)
        return 1
    from flexmech.io.results import dumps_json

    try:
        print(dumps_json(data) if getattr(args, "json", False) else text)
        sys.stdout.flush()
    except BrokenPipeError:  # e.g. `flexmech design --json | head`
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0


def _no_space_message(exc: OSError) -> str:
    """A full disk outside the result files (which say so themselves, ``io.results``): the
    compiled-kernel cache (Numba saving a kernel), or a file the error names."""
    import traceback

    from flexmech._environment import kernel_cache_dir

    frames = traceback.extract_tb(exc.__traceback__)
    if any(os.path.join("numba", "core", "caching") in frame.filename for frame in frames):
        where = f"while saving compiled kernels in {kernel_cache_dir()}"
        fix = "or point NUMBA_CACHE_DIR at a folder on another disk"
    else:
        where = f"while writing {exc.filename}" if exc.filename else "while writing a file"
        fix = "or choose another folder"
    return (f"no space left on the device or file size limit reached {where} "
            f"({os.strerror(exc.errno)}); free some space, raise the limit (ulimit -f) {fix}")
