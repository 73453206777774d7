"""A test-only hook for the fault tests (``tests/cli/test_faults.py``): harmless otherwise.

``test_hook(phase)`` does nothing unless the environment asks for it:

* ``FLEXMECH_TEST_PHASES=1`` writes ``flexmech-test: phase PHASE`` to stderr (once per phase),
  so that a test driving ``flexmech`` as a subprocess knows when to send it a signal;
* ``FLEXMECH_TEST_PAUSE=PHASE`` also sleeps there for up to 60 s (a signal ends the sleep as it
  ends the command), so that a short phase can be interrupted.

The phases: ``setup`` (the command has parsed its options; a cold cache compiles next),
``simulate`` (after each compiled chunk of the closed loop) and ``write`` (a result set is
complete in its staging folder, not yet renamed into place). Users never set these.
"""

from __future__ import annotations

import os
import sys
import time

_seen: set[str] = set()


def test_hook(phase: str) -> None:
    if not os.environ.get("FLEXMECH_TEST_PHASES") and not os.environ.get("FLEXMECH_TEST_PAUSE"):
        return
    if phase not in _seen:
        _seen.add(phase)
        print(f"flexmech-test: phase {phase}", file=sys.stderr, flush=True)
        if os.environ.get("FLEXMECH_TEST_PAUSE") == phase:
            time.sleep(60.0)
