"""Helpers of the explorer's browser tests: the served explorer, Debian's Chromium, waits.

The browser is Debian's ``chromium`` driven by Selenium through ``/usr/bin/chromedriver``
(no browser download; the flags keep it from calling home). Tests skip, saying why, when
bokeh, selenium or the browser is not installed.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run",
         "--disable-dev-shm-usage",
         "--window-size=1500,1100")
PILLARFLOW = (sys.executable, "-c", "import sys; from pillarflow.cli import main; sys.exit(main())")
"""The CLI run by this interpreter (pillarflow has no __main__)."""
IMG_DIR = Path(__file__).resolve().parents[2] / "docs" / "img"


def _skip_reason() -> str | None:
    try:
        import bokeh  # noqa: F401
    except ImportError:
        return "bokeh is not installed (pip install -e '.[explore]')"
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install -e '.[test]')"
    for exe in (CHROMIUM, CHROMEDRIVER):
        if not (os.path.exists(exe) or shutil.which(Path(exe).name)):
            return f"{exe} is absent (apt-get install chromium chromium-driver)"
    return None


SKIP = _skip_reason()


class Served:
    """A running ``pillarflow explore`` process and its JSON start line."""

    def __init__(self, paths: list[Path], export_dir: Path):
        cmd = [*PILLARFLOW, "explore", "--no-browser", "--json",
               "--export-dir", str(export_dir), *map(str, paths)]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True)
        line = self.proc.stdout.readline()
        if not line:
            err = self.proc.stderr.read()
            raise RuntimeError(f"explore did not start: {err[-2000:]}")
        self.info = json.loads(line)
        self.url = self.info["url"]

    def stop(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def make_driver():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for f in FLAGS:
        opts.add_argument(f)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    return webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)


def wait_ready(driver, timeout_s: float = 60.0) -> None:
    """Wait until BokehJS has a document with roots rendered (the session is live)."""
    t0 = time.monotonic()
    js = ("return (window.Bokeh && Bokeh.documents && Bokeh.documents.length > 0 && "
          "Bokeh.documents[0].roots().length > 0 && "
          "document.querySelectorAll('.bk-Canvas, .bk-Figure, .bk-Tabs, .bk-Column, "
          ".bk-Row').length > 0) ? true : false")
    while time.monotonic() - t0 < timeout_s:
        if driver.execute_script(js):
            time.sleep(0.8)  # let the first layout finish painting
            return
        time.sleep(0.2)
    raise AssertionError(f"the page did not render within {timeout_s} s")


def model_value(driver, name: str, prop: str = "value"):
    return driver.execute_script(
        "const m = Bokeh.documents[0].get_model_by_name(arguments[0]);"
        "return m === null ? null : m[arguments[1]];", name, prop)


def set_model(driver, name: str, value, prop: str = "value") -> None:
    driver.execute_script(
        "Bokeh.documents[0].get_model_by_name(arguments[0])[arguments[1]] = arguments[2];",
        name, prop, value)


def wait_for(predicate, timeout_s: float = 30.0, what: str = "condition"):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        v = predicate()
        if v:
            return v
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


def console_errors(driver) -> list[str]:
    return [e["message"] for e in driver.get_log("browser") if e["level"] == "SEVERE"]


def outside_requests(driver) -> list[str]:
    """URLs of every request the page made that is not to 127.0.0.1/localhost."""
    urls = driver.execute_script(
        "return performance.getEntriesByType('resource').map(e => e.name)"
        ".concat([location.href]);")
    for entry in driver.get_log("performance"):
        msg = json.loads(entry["message"])["message"]
        if msg.get("method") == "Network.requestWillBeSent":
            urls.append(msg["params"]["request"]["url"])
        elif msg.get("method") == "Network.webSocketCreated":
            urls.append(msg["params"]["url"])
    bad = []
    for u in urls:
        if u.startswith(("data:", "blob:", "about:")):
            continue
        host = u.split("://", 1)[-1].split("/", 1)[0].split(":", 1)[0]
        if host not in ("127.0.0.1", "localhost"):
            bad.append(u)
    return bad
