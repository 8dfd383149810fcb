"""The dashboard in a real browser (Debian's Chromium under chromedriver, Selenium) against the
emulated native board and its XBee link emulator: the page loads without console errors, a
design-and-flash from the page changes the table the board reports, the live plot receives the
samples of a move driven through the link, the counters change when the board drops frames, the
page's residual is the model's, and a read-only page refuses to flash.

Every wait is on a condition (host.dashboard.screenshot.wait_for), generous for a loaded host;
the tests of this module share one board, one server and one browser, and run in file order
(the move needs the flashed table: the board's built-in default is NO_DRIVE)."""
from __future__ import annotations

import json
import shutil

import pytest

from host import wire, xbee
from host.dashboard import model
from host.dashboard.screenshot import MoveDriver, chromium_driver, flash_from_page, wait_for
from host.dashboard.server import Access, ServerThread, create_app
from host.dashboard.session import BoardSession

pytestmark = pytest.mark.skipif(shutil.which("chromedriver") is None or shutil.which("chromium") is None,
                                reason="needs apt chromium chromium-driver (scripts/setup.sh installs them)")

WAIT_S = 120.0


@pytest.fixture(scope="module")
def session():
    with BoardSession.open("emulated", emulator="native") as s:
        s.start()
        yield s


@pytest.fixture(scope="module")
def access():
    return Access(read_only=False)


@pytest.fixture(scope="module")
def server(session, access):
    with ServerThread(create_app(session, access)) as srv:
        yield srv


@pytest.fixture(scope="module")
def driver():
    d = chromium_driver((1400, 1500))
    yield d
    d.quit()


@pytest.fixture(scope="module")
def page(driver, server, access):
    driver.get(server.url + f"?token={access.token}")
    wait_for("the page", lambda: driver.execute_script("return window.dashboard && window.dashboard.ready"), WAIT_S)
    return driver


def _text(driver, element_id: str) -> str:
    """An element's text read in one script (the counters' rows are re-rendered every state
    message: a found element can go stale before its text is read)."""
    return driver.execute_script("const e = document.getElementById(arguments[0]); return e ? e.innerText : '';",
                                 element_id)


def _severe(driver) -> list:
    return [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]


def test_page_loads_without_console_errors(page):
    wait_for("telemetry on the page", lambda: page.execute_script("return window.dashboard.samplesReceived") > 20,
             WAIT_S)
    wait_for("the counters", lambda: _text(page, "counter-overruns") not in ("", "-"), WAIT_S)
    for name in wire.COUNTER_NAMES:      # every counter of wire.json has its row
        assert page.find_element("id", f"counter-{name}")
    assert "write access" in _text(page, "access")
    assert _text(page, "table-fields") and "NO_DRIVE" in _text(page, "table-fields")
    assert _severe(page) == []


def test_design_and_flash_from_the_page_changes_the_boards_table(page, session):
    before = session.snapshot()["status"]["active_sequence"]
    page.find_element("id", "crane-file").send_keys(str(_preset("fmi")))
    wait_for("the crane's bands", lambda: page.execute_script("return window.dashboard.crane !== null"), WAIT_S)
    answer = flash_from_page(page, WAIT_S)
    assert f"sequence {before + 1} active" in answer
    design = page.execute_script("return window.dashboard.design")
    # the board reports the new table: its STATUS sequence, and the table it reads back is the dry run's
    wait_for("STATUS with the new sequence",
             lambda: session.snapshot()["status"]["active_sequence"] == before + 1, WAIT_S)
    active = model.table_view(session.active_table, 5000)
    assert active["tables"] == design["new"]["view"]["tables"] and active["sequence"] == before + 1
    wait_for("the page's table in force", lambda: page.execute_script(
        "return window.dashboard.table.view.sequence") == before + 1, WAIT_S)
    assert "NO_DRIVE" not in _text(page, "table-fields")
    log = _text(page, "job-log")
    assert "committed: sequence" in log and "the board answers" in log
    assert _severe(page) == []


def test_live_plot_receives_the_samples_of_a_move(page, session, tmp_path):
    """The trapezoid's joystick reaches full speed on the plot, and the shaped output's peak on the
    plot is the board's (from every telemetry sample, recorded meanwhile; the plot shows one in
    four). Not the peak of the profile as sent: on a loaded host the sender runs late and the
    board shapes what arrived."""
    import csv

    session.start_recording(tmp_path / "move.csv")
    with MoveDriver(session, repeat=1) as move:
        joystick = wait_for("the joystick at full speed on the plot", lambda: page.execute_script(
            "const m = Math.max(...document.getElementById('live').data[0].y); return m > 0.99 ? m : 0;"), WAIT_S)
        wait_for("the end of the move", lambda: move.moves_sent == 1, WAIT_S)
        wait_for("the stop on the plot", lambda: page.execute_script(
            "const y = document.getElementById('live').data[1].y; return y.length && y[y.length - 1] === 0;"), WAIT_S)
        peak = page.execute_script("return Math.max(...document.getElementById('live').data[1].y)")
    session.stop_recording()
    with open(tmp_path / "move.csv", newline="") as f:
        board_peak = max(int(r["output_0"]) for r in csv.DictReader(f)) / 32767
    assert joystick == pytest.approx(1.0, abs=1e-3)
    assert 0.5 < board_peak <= 1.0 and peak == pytest.approx(board_peak, abs=0.03)
    shown = page.execute_script("return document.getElementById('live').data.filter(t => t.yaxis === 'y2')"
                                ".map(t => [t.name, t.y.filter(v => v !== null).length])")
    assert {name for name, n in shown if n} >= {"QUALIFY", "SHAPE"}   # the state band of the move
    assert _severe(page) == []


def test_counters_change_when_frames_are_dropped(page, session):
    """Frames the board drops (TX64 with a payload that is not a joystick sample) count in
    radio_dropped, on the page."""
    import serial

    before = int(_text(page, "counter-radio_dropped"))
    with serial.Serial(session.link.endpoints["a"], timeout=0) as port:
        for k in range(5):
            port.write(xbee.encode_frame(xbee.Tx64(0, int(session.link.pair.b.addr64), 0,
                                                   b"not a joystick sample").to_bytes(), api_mode=2))
    wait_for("radio_dropped on the page", lambda: int(_text(page, "counter-radio_dropped")) >= before + 5, WAIT_S)
    assert int(_text(page, "radio-drops")) >= before + 5


def test_the_pages_residual_is_the_models(page, session):
    page.find_element("id", "res-speed").clear()
    page.find_element("id", "res-speed").send_keys("0.6")
    page.find_element("id", "res-go").click()
    shown = wait_for("the residual", lambda: "%" in _text(page, "residual-pct") and _text(page, "residual-pct"),
                     WAIT_S)
    crane = page.execute_script("return window.dashboard.crane")
    r = model.predicted_residual(model.table_view(session.active_table, 5000), crane["path"], speed_fraction=0.6)
    assert shown == f"{r['residual_pct']:.2f} %"


def test_record_from_the_page_keeps_every_sample(page, session, tmp_path):
    """Record and stop from the page: every tick between the first and last row is there, but
    for the samples the board itself says it dropped (telemetry_dropped)."""
    import csv

    path = tmp_path / "rec.csv"
    dropped0 = session.snapshot()["status"]["telemetry_dropped"]
    page.find_element("id", "rec-path").clear()
    page.find_element("id", "rec-path").send_keys(str(path))
    page.find_element("id", "rec-start").click()
    wait_for("rows in the recording", lambda: (session.snapshot()["recording"] or {}).get("rows", 0) > 300, WAIT_S)
    page.find_element("id", "rec-stop").click()
    wait_for("the file", lambda: "wrote" in _text(page, "rec-result"), WAIT_S)
    dropped = session.snapshot()["status"]["telemetry_dropped"] - dropped0
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    ticks = [int(r["tick"]) for r in rows]
    assert len(rows) > 300 and f"wrote {len(rows)} rows" in _text(page, "rec-result")
    assert sum(b - a - 1 for a, b in zip(ticks, ticks[1:])) <= dropped
    assert all(b > a for a, b in zip(ticks, ticks[1:]))
    assert set(rows[0]) >= {"tick", "state_0", "input_0", "output_0", "state_2", "output_2"}


def test_pair_from_the_page(page, session):
    other = "0013A20040A1B2C3"
    page.find_element("id", "p-addr").clear()
    page.find_element("id", "p-addr").send_keys(other)
    page.find_element("id", "p-set").click()
    wait_for("the board's pairing", lambda: f"paired with {other}" in _text(page, "pair-result"), WAIT_S)
    wait_for("PAIR_GET", lambda: (session.snapshot()["pair"] or {}).get("addr64") == other, WAIT_S)
    page.find_element("id", "p-addr").clear()
    page.find_element("id", "p-addr").send_keys("FFFF")           # broadcast: refused at once
    page.find_element("id", "p-set").click()
    wait_for("the refusal", lambda: "refused" in _text(page, "pair-result"), WAIT_S)
    page.find_element("id", "p-addr").clear()
    remote = f"{session.remote_addr64:016X}"
    page.find_element("id", "p-addr").send_keys(remote)
    page.find_element("id", "p-set").click()
    wait_for("the emulated remote paired again",
             lambda: (session.snapshot()["pair"] or {}).get("addr64") == remote and
             f"paired with {remote}" in _text(page, "pair-result"), WAIT_S)


def test_read_only_page_refuses_to_flash(driver, session):
    with ServerThread(create_app(session, Access(read_only=True))) as ro:
        seq = session.snapshot()["status"]["active_sequence"]
        jobs = sum(session.job(i) is not None for i in range(1, 1000))
        driver.get(ro.url)
        wait_for("the read-only page", lambda: driver.execute_script("return window.dashboard && window.dashboard.ready"),
                 WAIT_S)
        assert _text(driver, "access") == "read-only"
        assert not driver.find_element("id", "d-dry").is_enabled()
        assert not driver.find_element("id", "d-flash").is_enabled()
        assert not driver.find_element("id", "p-set").is_enabled()
        # a request made anyway (the page's own fetch, even with a token) is refused
        codes = driver.execute_async_script("""
            const done = arguments[arguments.length - 1];
            const h = {"Content-Type": "application/json", "X-Dashboard-Token": "whatever"};
            Promise.all(["/api/design", "/api/flash", "/api/pair", "/api/record"].map(p =>
                fetch(p, {method: "POST", headers: h, body: JSON.stringify({design: 1, action: "clear"})})
                .then(r => r.status))).then(done);""")
        assert codes == [403, 403, 403, 403]
        assert session.snapshot()["status"]["active_sequence"] == seq
        assert sum(session.job(i) is not None for i in range(1, 1000)) == jobs    # nothing reached the board


def _preset(name: str):
    from pathlib import Path

    import plant
    return Path(plant.__file__).parent / "presets" / f"{name}.toml"
