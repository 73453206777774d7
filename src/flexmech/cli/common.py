"""Options shared by several commands."""

from __future__ import annotations

import argparse

from flexmech.io.config import load_config


def add_json(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print machine-readable JSON")
    parser.add_argument("--quiet", action="store_true",
                        help="no progress line on the terminal (none is shown with --json or "
                             "when stderr is not a terminal; it appears once a run takes more "
                             "than 2 s)")


#: [s] A run shows its progress line once it has taken this long (quick commands stay clean).
PROGRESS_DELAY_S = 2.0
#: [s] How often the progress line is redrawn.
PROGRESS_TICK_S = 0.25


class ProgressLine:
    """The one progress line on stderr of a running command: ``flexmech study: fig7.5:
    NOC-LQG: crank speed - closed loop: t = 1.20 of 5 s [14 s]``, redrawn in place by a background thread every
    :data:`PROGRESS_TICK_S` once the run has taken :data:`PROGRESS_DELAY_S` (or at once after
    :meth:`show`), and erased when the run ends. After the label come the command's
    step (:meth:`show`) and the latest :meth:`set` (the library's
    :func:`flexmech._progress.report`). Silent under ``--json`` or
    ``--quiet`` and when stderr is not a terminal."""

    def __init__(self, args: argparse.Namespace, label: str) -> None:
        import sys
        import threading
        import time

        self.enabled = not (getattr(args, "json", False) or getattr(args, "quiet", False)) \
            and sys.stderr is not None and sys.stderr.isatty()
        self.label, self.stage, self.detail = label, "", ""
        self._start = time.monotonic()
        self._clock = time.monotonic
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._drawn = False
        self._last = ""
        self._forced = False
        self._thread = threading.Thread(target=self._run, name="flexmech-progress", daemon=True)

    def __enter__(self) -> ProgressLine:
        if self.enabled:
            self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        if self.enabled:
            self._stop.set()
            self._thread.join()
            self._erase()

    def set(self, detail: str) -> None:
        self.detail = detail

    def show(self, stage: str, *, now: bool = True) -> None:
        """Start a new step of the command (``fig7.5: ...``; the library's detail is cleared),
        drawn at once if ``now`` (a step a person should see at once)."""
        self.stage, self.detail = stage, ""
        if now:
            self._forced = True
            self._draw()

    def print(self, text: str) -> None:
        """Print ``text`` on stdout above the progress line (which the next tick redraws)."""
        import sys

        with self._lock:
            if self._drawn:
                sys.stderr.write("\r\033[K")
                sys.stderr.flush()
                self._drawn = False
            print(text, flush=True)

    def _run(self) -> None:
        while not self._stop.wait(PROGRESS_TICK_S):
            if self._forced or self._clock() - self._start >= PROGRESS_DELAY_S:
                self._draw()

    def _draw(self) -> None:
        import shutil
        import sys

        if not self.enabled:
            return
        width = shutil.get_terminal_size((100, 24)).columns - 1
        text = " ".join(part for part in (f"{self.label}:", self.stage,
                                          f"- {self.detail}" if self.stage and self.detail
                                          else self.detail,
                                          f"[{self._clock() - self._start:.0f} s]") if part)
        with self._lock:
            if self._drawn and text[:width] == self._last:
                return                              # nothing new to show
            sys.stderr.write("\r\033[K" + text[:width])
            sys.stderr.flush()
            self._drawn, self._last = True, text[:width]

    def _erase(self) -> None:
        import sys

        with self._lock:
            if self._drawn:
                sys.stderr.write("\r\033[K")
                sys.stderr.flush()
                self._drawn = False


def with_progress(handler):
    """A command handler run with its :class:`ProgressLine` (``args.progress_line``) listening
    to the library's reports."""
    import functools

    from flexmech._progress import listening

    @functools.wraps(handler)
    def run(args: argparse.Namespace):
        with ProgressLine(args, f"flexmech {args.command}") as line, listening(line.set):
            args.progress_line = line
            return handler(args)

    return run


def progress(args: argparse.Namespace, text: str, *, now: bool = True) -> None:
    """Start the step ``text`` on the command's progress line, drawn at once (``now``) or once
    the run has taken :data:`PROGRESS_DELAY_S`; nothing outside :func:`with_progress` and
    where the line is silent."""
    line = getattr(args, "progress_line", None)
    if line is not None:
        line.show(text, now=now)


#: A valid ``--set`` example for each preset's model (shown in ``--help``).
SET_EXAMPLES = {"cho1995-fourbar": "coupler.nodes=9",
                "cho1995-rotating-beam": "discretization.nodes=9",
                "cho1995-rotating-beam-experiment": "discretization.nodes=9",
                "kane1987-spinup": "discretization.nodes=9"}


def add_config_options(parser: argparse.ArgumentParser, default_preset: str) -> None:
    example = SET_EXAMPLES.get(default_preset, "discretization.nodes=9")
    group = parser.add_argument_group("configuration")
    group.add_argument("--preset", help=f"shipped preset to start from (default {default_preset}; "
                       "see `flexmech preset list`)")
    group.add_argument("--config", metavar="FILE", help="TOML config file (fields of the preset; "
                       "`preset = NAME` chooses the base)")
    group.add_argument("--set", dest="overrides", action="append", default=[],
                       metavar="PATH=VALUE", help=f"override one field, e.g. --set {example} "
                       "(repeatable; `flexmech preset show NAME` lists the fields)")


def config_from_args(args: argparse.Namespace, model: str, default_preset: str,
                     extra: list[str] | None = None) -> dict:
    """Resolve --preset/--config/--set (plus command-specific overrides ``extra``)."""
    preset = args.preset or (None if args.config else default_preset)
    return load_config(preset=preset, config=args.config,
                       overrides=list(args.overrides) + list(extra or []), model=model)


def table(rows: list[tuple[str, str]]) -> str:
    width = max(len(name) for name, _ in rows)
    return "\n".join(f"{name:<{width}}  {value}" for name, value in rows)


def fmt(values, digits: int = 4) -> str:
    return "[" + ", ".join(f"{v:.{digits}f}" for v in values) + "]"
