"""The dashboard in a real browser: Chromium (Debian's ``chromium`` and ``chromium-driver``)
driven by Selenium, for the docs figure and the browser tests.

* :func:`chromium_driver`: a headless Chromium with its console log kept;
* :class:`MoveDriver`: the paper's trapezoid sent as the paired remote through the emulated
  XBee link (module A of :class:`host.link_emulator.LinkEmulator`), again and again, in a thread;
* :func:`take_screenshot`: the emulated board, the dashboard, a crane file's bands and residual,
  a move in progress, and the page saved as PNG (``python -m host.dashboard screenshot OUT.png``).

Example::

    take_screenshot(Path("docs/figures/dashboard.png"))
"""
from __future__ import annotations

import shutil
import threading
import time
from pathlib import Path
from typing import Any, Callable

__all__ = ["MoveDriver", "PageTimeout", "chromium_driver", "flash_from_page", "take_screenshot", "wait_for"]


class PageTimeout(AssertionError):
    """A condition on the page (or the board) did not come true in time."""


def chromium_driver(window_px: tuple[int, int] = (1400, 1500)) -> Any:
    """A headless Chromium under chromedriver (Selenium), its browser console log readable with
    ``driver.get_log("browser")``. Raises :class:`host.dashboard.cli.NoBrowser` when Selenium,
    ``chromium`` or ``chromedriver`` is missing (the message names the apt packages)."""
    from host.dashboard.cli import NoBrowser

    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        raise NoBrowser("Selenium is not installed (pip install selenium, in the project's test extras)") from None
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    drv = shutil.which("chromedriver")
    if browser is None or drv is None:
        raise NoBrowser("no Chromium: apt-get install chromium chromium-driver")
    opts = webdriver.ChromeOptions()
    opts.binary_location = browser
    for a in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--disable-gpu",
              f"--window-size={window_px[0]},{window_px[1]}", "--hide-scrollbars"):
        opts.add_argument(a)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    try:
        driver = webdriver.Chrome(service=Service(drv), options=opts)
    except Exception as exc:  # selenium's WebDriverException: a browser that does not start
        raise NoBrowser(f"Chromium did not start under chromedriver: {str(exc).splitlines()[0]}") from None
    driver.set_script_timeout(60)
    driver.set_page_load_timeout(120)
    return driver


def wait_for(what: str, cond: Callable[[], Any], timeout_s: float = 60.0, poll_s: float = 0.1) -> Any:
    """``cond()`` polled until it is truthy (returned), or AssertionError naming ``what`` after
    ``timeout_s`` s. A wait on a condition, never a fixed sleep: a loaded host only makes it longer."""
    try:
        from selenium.common.exceptions import StaleElementReferenceException, TimeoutException
        retry: tuple[type[BaseException], ...] = (TimeoutException, StaleElementReferenceException)
    except ImportError:  # pragma: no cover - selenium is a test dependency
        retry = (TimeoutError,)
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            v = cond()
        except retry:   # a renderer busy past the script timeout, an element re-rendered: ask again
            v = None
        if v:
            return v
        if time.monotonic() > deadline:
            raise PageTimeout(f"timed out after {timeout_s:g} s waiting for {what}")
        time.sleep(poll_s)


class MoveDriver:
    """Sends the paper's trapezoid (:func:`host.joystick_profiles.trapezoid`, 200 Hz) as the
    remote paired with the emulated board, through module A of the session's link emulator,
    ``repeat`` times (0: until :meth:`stop`) with ``rest_s`` s at rest between moves."""

    def __init__(self, session: Any, *, repeat: int = 0, rest_s: float = 1.5, session_number: int = 1) -> None:
        from host import joystick_profiles as jp
        from host.joystick import JoystickSender

        if session.link is None:
            raise ValueError("MoveDriver needs an emulated board (its link emulator)")
        self.sender = JoystickSender(session.link.endpoints["a"], dest64=int(session.link.pair.b.addr64),
                                     want_status=False, session=session_number)
        self.profile = jp.trapezoid(200.0, lead_s=0.2)
        self.repeat = int(repeat)
        self.rest_s = float(rest_s)
        self.moves_sent = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="dashboard-move", daemon=True)

    def _run(self) -> None:
        import numpy as np

        rest = np.zeros(int(self.rest_s * 200), dtype=np.int16)
        while not self._stop.is_set() and (self.repeat == 0 or self.moves_sent < self.repeat):
            for chunk in (self.profile, rest):
                for k in range(0, chunk.size, 20):   # 0.1 s pieces: stop() takes effect soon
                    if self._stop.is_set():
                        return
                    self.sender.run(chunk[k:k + 20], 200.0)
            self.moves_sent += 1

    def start(self) -> "MoveDriver":
        """Start sending in a thread."""
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop after the current 0.1 s piece and close the port."""
        self._stop.set()
        self._thread.join(timeout=10)
        self.sender.close()

    def __enter__(self) -> "MoveDriver":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def _upload_crane(driver: Any, crane: str) -> None:
    """Load the crane file (or a preset's file) into the page's file input."""
    from host.design import resolve_crane

    path = Path(crane)
    if not path.is_file():
        import plant

        path = Path(plant.__file__).parent / "presets" / f"{crane}.toml"
        if not path.is_file():
            resolve_crane(crane)     # the one-line error of an unknown name
            raise ValueError(f"--crane {crane}: no crane file to show")
    driver.find_element("id", "crane-file").send_keys(str(path.resolve()))


def flash_from_page(driver: Any, timeout_s: float = 180.0) -> str:
    """Click the page's dry run, wait for the new table beside the current one, click write/read
    back/commit and wait for the board's answer; returns that answer's line."""
    driver.find_element("id", "d-dry").click()
    wait_for("the dry run", lambda: driver.execute_script(
        "const j = window.dashboard.lastJob; return j && j.kind === 'design' && j.state;"), timeout_s=timeout_s)
    job = driver.execute_script("return window.dashboard.lastJob")
    if job["state"] != "done":
        raise PageTimeout(f"the dry run failed: {job['error']}")
    wait_for("the flash button", lambda: driver.find_element("id", "d-flash").is_enabled())
    driver.find_element("id", "d-flash").click()
    return wait_for("the board's answer", lambda: driver.find_element("id", "flash-result").text, timeout_s=timeout_s)


def take_screenshot(output: Path, *, emulator: str = "native", crane: str = "fmi",
                    window_px: tuple[int, int] = (1400, 1500), log: Callable[[str], None] = lambda s: None) -> Path:
    """Write the docs figure: the dashboard of the emulated board during a move.

    Starts the emulated board with its link (:meth:`host.dashboard.session.BoardSession.open`),
    serves the page on a free localhost port, loads ``crane`` (file or preset) for the mode
    bands and the predicted residual, drives trapezoids through the link and saves the page once
    the shaped output is past its first half of a move. Returns ``output``. Raises NoBrowser,
    EmulatorError, ValueError (a crane that does not load, an output not ending in .png).
    """
    from host.dashboard.server import Access, ServerThread, create_app
    from host.dashboard.session import BoardSession

    output = Path(output)
    if output.suffix.lower() != ".png":
        raise ValueError(f"screenshot: the output must end in .png, got {output.name!r}")
    if not output.parent.is_dir():
        raise ValueError(f"screenshot: no such folder {output.parent}")
    driver = chromium_driver(window_px)
    try:
        with BoardSession.open("emulated", emulator=emulator, log=log) as session:
            session.start()
            access = Access(read_only=False)
            with ServerThread(create_app(session, access)) as srv:
                driver.get(srv.url + f"?token={access.token}")
                wait_for("the page", lambda: driver.execute_script("return window.dashboard && window.dashboard.ready"))
                _upload_crane(driver, crane)
                wait_for("the crane's bands", lambda: driver.execute_script("return window.dashboard.crane !== null"))
                flash_from_page(driver)
                driver.find_element("id", "res-go").click()
                wait_for("the predicted residual", lambda: "%" in driver.find_element("id", "residual-pct").text,
                         timeout_s=120)
                with MoveDriver(session):
                    # the output near the top of a move: the shaped ramp is on the plot
                    wait_for("a move on the plot", lambda: driver.execute_script(
                        "const d = document.getElementById('live').data; const y = d[1].y;"
                        "return y.length > 300 && y[y.length - 1] > 0.6;"), timeout_s=120)
                    # the whole page: the window as tall as the document, then one more drawn frame
                    height = int(driver.execute_script("return document.documentElement.scrollHeight"))
                    driver.set_window_size(window_px[0], max(window_px[1], height + 140))
                    n = driver.execute_script("return window.dashboard.samplesReceived")
                    wait_for("a redraw", lambda: driver.execute_script("return window.dashboard.samplesReceived") > n + 20)
                    driver.save_screenshot(str(output))
        log(f"screenshot of {window_px[0]} x {window_px[1]} px")
    finally:
        driver.quit()
    return output
