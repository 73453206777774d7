"""The report in a real browser: headless Chromium, driven over the DevTools protocol.

Why the DevTools protocol (CDP) and not ``--dump-dom`` or ``--enable-logging=stderr``: CDP
reports console messages and uncaught exceptions as structured events (level, text, source)
rather than log lines whose format changes between Chromium releases, and it evaluates
JavaScript in the live page, so the test can press Play and read the slider and the frame
counter while the animation runs in real time (a ``--virtual-time-budget`` dump does not run
plotly's requestAnimationFrame loop reliably). The client is ``websocket-client`` (dev extra);
Chromium listens on 127.0.0.1 only, on a port it chooses itself (``--remote-debugging-port=0``).

Chromium missing: the test skips on a developer's machine and fails under CI (``CI=true``),
where ``.ci/run`` installs it.
"""

import base64
import io
import json
import os
import queue
import re
import shutil
import subprocess
import threading
import time
import urllib.request

import pytest
from PIL import Image

from flexmech.io.results import write_text
from flexmech.viz.recorded import read_result
from flexmech.viz.report import report_html

IN_CI = os.environ.get("CI", "").lower() == "true"


def _require(what: str, fix: str):
    if IN_CI:
        pytest.fail(f"{what} is missing under CI: {fix}")
    pytest.skip(f"{what} is not installed ({fix})")


class DevTools:
    """A minimal CDP client over one page's websocket: commands, and the events seen."""

    def __init__(self, url: str):
        import websocket

        self.socket = websocket.create_connection(url, timeout=30, suppress_origin=True)
        self.next_id = 0
        self.events: list[dict] = []

    def call(self, method: str, **params) -> dict:
        self.next_id += 1
        self.socket.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        while True:
            message = json.loads(self.socket.recv())
            if message.get("id") == self.next_id:
                if "error" in message:
                    raise AssertionError(f"{method}: {message['error']}")
                return message.get("result", {})
            self.events.append(message)

    def evaluate(self, expression: str):
        result = self.call("Runtime.evaluate", expression=expression, returnByValue=True,
                           awaitPromise=True)
        if "exceptionDetails" in result:
            raise AssertionError(f"{expression}: {result['exceptionDetails']}")
        return result["result"].get("value")

    def wait_for(self, expression: str, timeout: float = 20.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            value = self.evaluate(expression)
            if value:
                return value
            time.sleep(0.1)
        raise AssertionError(f"timed out waiting for {expression}")

    def close(self):
        self.socket.close()


@pytest.fixture
def chromium(tmp_path):
    """A headless Chromium on 127.0.0.1; yields a :class:`DevTools` on its blank page."""
    executable = shutil.which("chromium")
    if executable is None:
        _require("chromium", "apt-get install chromium")
    try:
        import websocket  # noqa: F401
    except ImportError:
        _require("websocket-client", "pip install -e '.[dev]'")
    process = subprocess.Popen(
        [executable, "--headless=new", "--no-sandbox", "--disable-gpu", "--no-first-run",
         "--no-default-browser-check", "--disable-extensions", "--mute-audio",
         f"--user-data-dir={tmp_path / 'profile'}", "--remote-debugging-address=127.0.0.1",
         "--remote-debugging-port=0", "--window-size=1200,1500", "about:blank"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: [lines.put(line) for line in process.stderr],
                     daemon=True).start()
    tools = None
    try:
        port, seen, deadline = None, [], time.monotonic() + 30
        while port is None and time.monotonic() < deadline:
            try:
                line = lines.get(timeout=1)
            except queue.Empty:
                continue
            seen.append(line)
            match = re.search(r"DevTools listening on ws://127\.0\.0\.1:(\d+)/", line)
            port = int(match.group(1)) if match else None
        assert port, f"Chromium did not open its DevTools port: {''.join(seen)[-2000:]}"
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as reply:
            pages = [t for t in json.load(reply) if t["type"] == "page"]
        tools = DevTools(pages[0]["webSocketDebuggerUrl"])
        yield tools
    finally:
        if tools is not None:
            tools.close()
        process.terminate()
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def test_report_loads_plays_and_shows_the_mechanism(result_folder, tmp_path, chromium):
    page = tmp_path / "report.html"
    write_text(page, report_html(read_result(result_folder), max_frames=40))
    tools = chromium
    tools.call("Runtime.enable")
    tools.call("Log.enable")
    tools.call("Page.enable")
    tools.call("Emulation.setDeviceMetricsOverride", width=1200, height=1500,
               deviceScaleFactor=1, mobile=False)
    tools.call("Page.navigate", url=page.as_uri())
    tools.wait_for("document.readyState === 'complete'")
    tools.wait_for("typeof Plotly !== 'undefined' && "
                   "!!document.getElementById('mechanism')._fullLayout && "
                   "!!document.getElementById('time-series')._fullLayout")
    assert tools.evaluate("document.getElementById('frame-counter').textContent") == "0"
    assert tools.evaluate("document.getElementById('mechanism')._fullLayout.sliders[0].active") \
        == 0

    # Play: the frame counter and the slider advance; Pause: they stop.
    press = ("Array.from(document.querySelectorAll('#mechanism .updatemenu-button'))"
             ".find(b => b.textContent.trim() === '{}')"
             ".dispatchEvent(new MouseEvent('click', {{bubbles: true}}))")
    tools.evaluate(press.format("Play"))
    frame = int(tools.wait_for("Number(document.getElementById('frame-counter').textContent) "
                               ">= 5 && document.getElementById('frame-counter').textContent"))
    assert frame >= 5
    tools.evaluate(press.format("Pause"))
    time.sleep(0.3)
    paused = tools.evaluate("document.getElementById('frame-counter').textContent")
    slider = tools.evaluate("document.getElementById('mechanism')._fullLayout.sliders[0].active")
    time.sleep(0.5)
    assert tools.evaluate("document.getElementById('frame-counter').textContent") == paused
    assert int(paused) >= 5 and slider == int(paused)

    shot = tools.call("Page.captureScreenshot", format="png")["data"]
    image = Image.open(io.BytesIO(base64.b64decode(shot))).convert("RGB")
    colours = image.getcolors(maxcolors=1 << 20)
    assert image.size == (1200, 1500)
    assert len(colours) > 50, "the screenshot is (nearly) one colour"
    if os.environ.get("FLEXMECH_SCREENSHOT"):
        image.save(os.environ["FLEXMECH_SCREENSHOT"])

    errors = [e for e in tools.events if
              (e.get("method") == "Runtime.consoleAPICalled"
               and e["params"]["type"] in ("error", "assert"))
              or e.get("method") == "Runtime.exceptionThrown"
              or (e.get("method") == "Log.entryAdded"
                  and e["params"]["entry"]["level"] == "error")]
    assert not errors, json.dumps(errors)[:3000]
