"""What a long computation is doing, for whoever listens (the ``flexmech`` command's progress
line); nothing by default.

Numerical code never prints (STYLE.md): it calls :func:`report` with a short text ("closed
loop: t = 1.20 of 5 s"), which does nothing unless a caller has installed a listener with
:func:`listening` around the computation. The listener lives in a context variable: it is
seen by the code the caller runs (in that thread) and by nothing else in the process.
"""

from __future__ import annotations

import contextlib
import contextvars
from collections.abc import Callable, Iterator

_LISTENER: contextvars.ContextVar[Callable[[str], None] | None] = contextvars.ContextVar(
    "flexmech_progress_listener", default=None)


def report(text: str) -> None:
    """Tell the listener, if any, what the computation is doing now (cheap when none)."""
    listener = _LISTENER.get()
    if listener is not None:
        listener(text)


def active() -> bool:
    """Whether a listener is installed (to skip composing texts nobody reads)."""
    return _LISTENER.get() is not None


@contextlib.contextmanager
def listening(listener: Callable[[str], None]) -> Iterator[None]:
    """Send every :func:`report` made inside the block to ``listener``."""
    token = _LISTENER.set(listener)
    try:
        yield
    finally:
        _LISTENER.reset(token)


def sample_instants(steps: int, sample_time: float,
                    duration: float) -> Iterator[tuple[int, float]]:
    """``(k, t = k T)`` for the samples of a closed loop, reporting "closed loop: t = ... of
    ... s" every 1 % of them: the progress of every sample-by-sample loop, said once."""
    every = max(steps // 100, 1)
    for k in range(steps):
        t = k * sample_time
        if k % every == 0:
            report(f"closed loop: t = {t:.2f} of {duration:g} s")
        yield k, t
