"""One vocabulary across the command lines (issue 12): every CLI's ``--help`` (each
subcommand) against :data:`crane_shaper.vocab.CONCEPTS`, the deprecated aliases, the JSON
keys of the ``--json`` outputs against :data:`crane_shaper.vocab.JSON_SCHEMAS`, and the
"Vocabulary" table of ``docs/cli.md``.

The help is the real ``--help`` text of each entry point (run in-process: the same
``main`` the console scripts and ``python -m`` call), parsed like a reader would: option
lines start with ``-``, their help runs until the next option line.
"""
from __future__ import annotations

import importlib
import json
import re
from pathlib import Path
from typing import Any, Iterator

import pytest

from crane_shaper import vocab

ROOT = Path(__file__).resolve().parents[2]

#: entry point module -> its main
ENTRY_POINTS = {
    "shapers": "shapers.cli",
    "plant": "plant.cli",
    "hil": "hil.cli",
    "hil.e2e_run": "hil.e2e_run",
    "host.design_and_flash": "host.design_and_flash",
    "host.link_emulator": "host.link.cli",
    "host.joystick": "host.joystick",
    "host.pair": "host.pair",
    "host.flash_firmware": "host.flash_firmware",
    "host.dashboard": "host.dashboard.cli",
}

#: Commands that report results (a figure, a table, a design): they must have --json.
MUST_HAVE_JSON = {
    ("shapers", "design"), ("shapers", "check"), ("shapers", "paper"),
    ("plant", "modes"), ("plant", "identify"), ("plant", "bands"), ("plant", "envelope"),
    ("plant", "track"), ("plant", "residual"), ("plant", "calibrate"),
    ("hil", "run"), ("hil", "suite"), ("hil", "timing"),
    ("hil.e2e_run",), ("host.design_and_flash",), ("host.link_emulator",), ("host.joystick",),
}


def _help(capsys: pytest.CaptureFixture[str], module: str, argv: list[str]) -> str:
    main = importlib.import_module(ENTRY_POINTS[module]).main
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--help"])
    assert exc.value.code == 0
    return capsys.readouterr().out


def _subcommands(help_text: str) -> list[str]:
    m = re.search(r"^positional arguments:\n  \{([\w,-]+)\}", help_text, re.M)
    return m.group(1).split(",") if m else []


def _commands(capsys: pytest.CaptureFixture[str]) -> Iterator[tuple[tuple[str, ...], str]]:
    """(command path, its --help text) of every entry point and each of its subcommands."""
    for module in ENTRY_POINTS:
        top = _help(capsys, module, [])
        subs = _subcommands(top)
        if not subs:
            yield (module,), top
        for sub in subs:
            yield (module, sub), _help(capsys, module, [sub])


def _options(help_text: str) -> dict[str, str]:
    """Option string -> the whole help of its entry (whitespace collapsed)."""
    opts: dict[str, str] = {}
    entry: list[str] = []
    names: list[str] = []

    def flush() -> None:
        text = " ".join(" ".join(entry).split())
        for n in names:
            opts[n] = text

    for line in help_text.splitlines():
        m = re.match(r"^\s{2,}(-{1,2}\w[\w-]*(?:[ =][^,\s]+)?(?:, -{1,2}\w[\w-]*(?:[ =][^,\s]+)?)*)(\s{2,}.*)?$", line)
        if m:
            flush()
            names = [p.split()[0].split("=")[0] for p in m.group(1).split(", ")]
            entry = [m.group(2) or ""]
        elif names and line.startswith(" " * 6):
            entry.append(line)
        else:
            flush()
            names, entry = [], []
    flush()
    return opts


@pytest.fixture(scope="module")
def helps() -> dict[tuple[str, ...], str]:
    """Every command's --help (module-scoped: walked once)."""
    import io
    import contextlib

    class _Cap:
        def __init__(self) -> None:
            self.buf = io.StringIO()

        def readouterr(self) -> Any:
            out = self.buf.getvalue()
            self.buf.seek(0)
            self.buf.truncate()
            return type("R", (), {"out": out})()

    cap = _Cap()
    result = {}
    with contextlib.redirect_stdout(cap.buf):
        for path, text in _commands(cap):  # type: ignore[arg-type]
            result[path] = text
    return result


def test_the_walk_finds_every_subcommand(helps):
    names = set(helps)
    for expected in [("shapers", "design"), ("shapers", "check"), ("plant", "identify"),
                     ("plant", "bands"), ("hil", "run"), ("hil", "timing"), ("hil.e2e_run",),
                     ("host.design_and_flash",), ("host.link_emulator",), ("host.joystick",)]:
        assert expected in names
    assert len(names) >= 17


def test_option_parser_reads_argparse_help():
    text = ("options:\n  -h, --help            show this help\n"
            "  -o OUTPUT, --output OUTPUT\n                        the file\n"
            "  --vtol VTOL           a fraction (0.05 = 5 %;\n                        default 0.05)\n")
    opts = _options(text)
    assert opts["--output"] == opts["-o"] == "the file"
    assert opts["--vtol"] == "a fraction (0.05 = 5 %; default 0.05)"


def test_no_command_offers_an_old_spelling(helps):
    bad = []
    for path, text in helps.items():
        opts = _options(text)
        for c in vocab.CONCEPTS.values():
            for name in c.forbidden:
                if name in opts:
                    bad.append(f"{' '.join(path)}: {name} (use {c.flag})")
    assert not bad, bad


def test_every_shared_flag_says_its_unit(helps):
    bad = []
    for path, text in helps.items():
        opts = _options(text)
        for c in vocab.CONCEPTS.values():
            if c.flag in opts:
                for word in c.help_must:
                    if word not in opts[c.flag]:
                        bad.append(f"{' '.join(path)} {c.flag}: help lacks {word!r}: {opts[c.flag]!r}")
            if len(c.flags) == 2 and c.flag in opts and c.flags[0] not in opts:
                bad.append(f"{' '.join(path)} {c.flag}: without its short form {c.flags[0]}")
    assert not bad, bad


def test_a_mode_count_is_n_modes(helps):
    """--modes is a list of Hz everywhere; the count is plant identify's --n-modes."""
    assert "--n-modes" in _options(helps[("plant", "identify")])
    assert "--modes" not in _options(helps[("plant", "identify")])


def test_every_reporting_command_has_json(helps):
    missing = [" ".join(p) for p in sorted(MUST_HAVE_JSON) if "--json" not in _options(helps[p])]
    assert not missing


def test_help_has_no_rst_markup(helps):
    assert not [p for p, t in helps.items() if "``" in t or ":func:" in t]


def test_help_of_every_argument(helps):
    """Every positional and option has a help line (none is a bare name)."""
    bad = []
    for path, text in helps.items():
        for name, h in _options(text).items():
            if not h:
                bad.append(f"{' '.join(path)} {name}")
        for m in re.finditer(r"^positional arguments:\n((?:  .*\n)+)", text, re.M):
            for line in m.group(1).splitlines():
                if re.match(r"^  \S+$", line) and not line.strip().startswith("{"):
                    bad.append(f"{' '.join(path)} positional {line.strip()}")
    assert not bad, bad


# --------------------------------------------------------------------------------------------
# Deprecated aliases: each still works and warns once
# --------------------------------------------------------------------------------------------

def _parse(module: str, argv: list[str]) -> Any:
    mod = importlib.import_module(ENTRY_POINTS[module])
    build = getattr(mod, "build_parser", None) or getattr(mod, "_parser")
    return build().parse_args(argv)


@pytest.mark.parametrize("module, argv, dest, value, old, new", [
    ("shapers", ["design", "direct", "--sample-time", "0.005"], "tick_us", 5000, "--sample-time", "--tick-us"),
    ("shapers", ["design", "direct", "--quantize-sample-time", "0.01"], "quantize_tick_us", 10000,
     "--quantize-sample-time", "--quantize-tick-us"),
    ("plant", ["bands", "--max-amplitude", "20"], "max_amplitude_deg", 20.0, "--max-amplitude",
     "--max-amplitude-deg"),
    ("plant", ["identify", "x.csv", "--modes", "3"], "n_modes", 3, "--modes", "--n-modes"),
    ("hil.e2e_run", ["--out", "rep"], "output", Path("rep"), "--out", "--output"),
    ("hil.e2e_run", ["--full-speed", "0.5"], "full_speed_mps", 0.5, "--full-speed", "--full-speed-mps"),
    ("host.design_and_flash", ["--out", "x.bin"], "output", Path("x.bin"), "--out", "--output"),
])
def test_deprecated_alias_works_and_warns(capsys, module, argv, dest, value, old, new):
    args = _parse(module, argv)
    assert getattr(args, dest) == value
    err = capsys.readouterr().err
    assert err == f"warning: {old} is deprecated, use {new}\n"


def test_canonical_spelling_does_not_warn(capsys):
    assert _parse("shapers", ["design", "direct", "--tick-us", "5000"]).tick_us == 5000
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("seconds, us", [("0.005", 5000), ("0.001", 1000), ("2.5e-05", 25), ("1", 1000000)])
def test_sample_time_converts_exactly(seconds, us):
    assert vocab.seconds_to_tick_us(seconds) == us


@pytest.mark.parametrize("seconds", ["0.0050005", "1e-7", "0", "-0.005", "nan", "x"])
def test_sample_time_not_whole_microseconds_is_refused(seconds):
    from shapers.cli import main
    assert main(["design", "direct", "--band", "1:1.2", "--sample-time", seconds]) == 2


def test_scenario_qualify_s_is_read_as_ms_with_a_warning(tmp_path, capsys):
    from hil.scenarios import load_scenario
    src = (ROOT / "hil" / "scenarios" / "paper-trapezoid.toml").read_text()
    assert "qualify_ms = 200" in src
    old = tmp_path / "old.toml"
    old.write_text(src.replace("qualify_ms = 200", "qualify_s = 0.25"))
    sc = load_scenario(str(old))
    assert "warning: scenario key firmware.qualify_s is deprecated, use qualify_ms" in capsys.readouterr().err
    assert sc.firmware.qualify_ms == pytest.approx(250.0)
    assert sc.firmware.qualify_ticks == 50
    new = load_scenario(str(ROOT / "hil" / "scenarios" / "paper-trapezoid.toml"))
    assert new.firmware.qualify_ticks == 40 and capsys.readouterr().err == ""
    both = tmp_path / "both.toml"
    both.write_text(src.replace("qualify_ms = 200", "qualify_ms = 200\nqualify_s = 0.2"))
    with pytest.raises(ValueError, match="not both"):
        load_scenario(str(both))


# --------------------------------------------------------------------------------------------
# JSON keys
# --------------------------------------------------------------------------------------------

def _keys_everywhere(obj: Any) -> Iterator[str]:
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield k
            yield from _keys_everywhere(v)
    elif isinstance(obj, list):
        for v in obj:
            yield from _keys_everywhere(v)


def _check(obj: dict, schema: str) -> None:
    assert vocab.check_keys(obj, schema) == []


def _no_old_keys(doc: Any) -> None:
    old = sorted(set(_keys_everywhere(doc)) & vocab.FORBIDDEN_JSON_KEYS)
    assert not old, old


def _json(capsys, module: str, argv: list[str], code: int = 0) -> dict:
    import inspect
    import sys
    main = importlib.import_module(ENTRY_POINTS[module]).main
    kw = {"out": sys.stdout, "err": sys.stderr} if "out" in inspect.signature(main).parameters else {}
    assert main(argv, **kw) == code
    out = capsys.readouterr().out
    doc = json.loads(out)  # one JSON object, nothing else on stdout
    assert isinstance(doc, dict)
    _no_old_keys(doc)
    return doc


def test_shapers_design_and_check_json(capsys, tmp_path):
    f = tmp_path / "sh.json"
    doc = _json(capsys, "shapers", ["design", "direct", "--modes", "1.1", "--tick-us", "10000",
                                    "--quantize", "--quantize-tick-us", "10000", "--json", "-o", str(f)])
    _check(doc, "shaper")
    for b in doc["bands"]:
        _check(b, "band")
    _check(doc["quantized"], "table")
    assert doc["quantized"]["tick_us"] == 10000
    # the grid is the tick: every impulse time a whole number of 10 ms ticks
    assert all(abs(t / 0.01 - round(t / 0.01)) < 1e-9 for t in doc["times_s"])
    chk = _json(capsys, "shapers", ["check", str(f), "--json"])
    for b in chk["bands"]:
        _check(b, "band")


def test_plant_json(capsys, tmp_path):
    modes = _json(capsys, "plant", ["modes", "--json"])
    _check(modes, "modes")
    bands = _json(capsys, "plant", ["bands", "--json", "--max-amplitude-deg", "20"])
    assert len(bands["bands"]) == len(modes["frequencies_hz"])
    for b, f in zip(bands["bands"], modes["frequencies_hz"]):
        _check(b, "band")
        assert b["low_hz"] <= f + 1e-9 and b["high_hz"] >= b["low_hz"]
    csv = tmp_path / "u.csv"
    from plant.cli import main
    assert main(["simulate", "-o", str(csv), "--t-end", "8"]) == 0
    capsys.readouterr()
    ident = _json(capsys, "plant", ["identify", str(csv), "--json", "--n-modes", "2"])
    for sig in ("theta1_deg", "theta2_deg"):
        _check(ident[sig], "modes")
        assert len(ident[sig]["frequencies_hz"]) == 2
    assert ident["theta1_deg"]["frequencies_hz"][0] == pytest.approx(modes["frequencies_hz"][0], abs=0.05)
    env = _json(capsys, "plant", ["envelope", "--preset", "bay", "--lengths", "3", "--json"])
    _check(env, "modes")


def test_design_and_flash_json(capsys, tmp_path):
    doc = _json(capsys, "host.design_and_flash", ["--modes", "1.1", "--dry-run", "--json"])
    _check(doc["shaper"], "shaper")
    _check(doc["table"], "table")
    for b in doc["bands"]:
        _check(b, "band")
    # the project's one insensitivity default: the band [(1 - I/2) f, (1 + I/2) f]
    i = vocab.DEFAULT_INSENSITIVITY
    assert (doc["bands"][0]["low_hz"], doc["bands"][0]["high_hz"]) == pytest.approx((1.1 * (1 - i / 2), 1.1 * (1 + i / 2)))
    assert sum(doc["table"]["gains_q"]) == 2 ** doc["table"]["q_bits"]
    assert doc["written"] is False and doc["target"] == "dry-run"


def test_a_shapers_json_is_flashed_by_design_and_flash(capsys, tmp_path):
    """shapers design -o FILE, then design_and_flash --shaper FILE: the same taps on the tick,
    V after quantization recomputed here from the table."""
    import numpy as np
    from shapers import Band, worst_vibration
    from shapers.core import Shaper

    f = tmp_path / "sh.json"
    sh = _json(capsys, "shapers", ["design", "direct", "--modes", "1.1,2.8", "--tick-us", "5000",
                                   "--json", "-o", str(f)])
    doc = _json(capsys, "host.design_and_flash", ["--shaper", str(f), "--dry-run", "--json"])
    t = doc["table"]
    # on a 5 ms grid already: the delays are the times, in ticks
    assert t["delays_ticks"] == [round(x / 0.005) for x in sh["times_s"]]
    gains = np.array(t["gains_q"]) / 2.0 ** t["q_bits"]
    q = Shaper(gains, np.array(t["delays_ticks"]) * t["tick_us"] * 1e-6)
    for b, v in zip(sh["bands"], t["worst_v"]):
        assert worst_vibration(q, Band.from_dict(b)) == pytest.approx(v, rel=1e-6)
    assert max(t["worst_v"]) <= 0.05
    # too tight a --vtol for the quantized table: infeasible (3) with its V, as a design
    bad = _json(capsys, "host.design_and_flash", ["--shaper", str(f), "--dry-run", "--json",
                                                  "--vtol", "0.001"], code=3)
    # (best_v: the best the LSB search of the gains reaches, no worse than plain rounding)
    assert 0.001 < bad["best_v"] <= max(t["worst_v"]) + 1e-12
    assert capsys.readouterr().err == ""
    # a --shaper with design flags: bad arguments
    from host.design_and_flash import main
    assert main(["--shaper", str(f), "--modes", "1.1", "--dry-run"]) == 2
    assert main(["--shaper", str(tmp_path / "none.json"), "--dry-run"]) == 2


def test_link_emulator_json_is_one_object():
    import subprocess
    import sys
    r = subprocess.run([sys.executable, "-m", "host.link_emulator", "--duration", "0.2", "--json"],
                       capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert set(doc) == {"modules", "counters"}
    assert doc["modules"]["a"]["endpoint"] in r.stderr     # the start-up lines went to stderr
    assert doc["counters"]["channel"]["delivered"] == 0


def test_design_dict_is_what_hil_reports():
    """hil run --json reports design_dict; its keys follow the schemas."""
    from host.design import default_limits, design, design_dict, spec_for_modes
    d = design_dict(design(spec_for_modes([1.1], 0.4), default_limits(5000)))
    _check(d["shaper"], "shaper")
    _check(d["table"], "table")
    for b in d["bands"]:
        _check(b, "band")
    _no_old_keys(d)


# --------------------------------------------------------------------------------------------
# docs/cli.md
# --------------------------------------------------------------------------------------------

def test_docs_vocabulary_table_lists_every_concept():
    text = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    m = re.search(r"^## Vocabulary\n(.*?)(?=^## )", text, re.S | re.M)
    assert m, "docs/cli.md has no '## Vocabulary' section"
    rows = {}
    for line in m.group(1).splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 5 and cells[0].startswith("`-"):
            rows[cells[0].strip("`").split(",")[-1].strip().strip("`")] = cells
    for c in vocab.CONCEPTS.values():
        assert c.flag in rows, f"{c.flag} missing from docs/cli.md's vocabulary table"
        row = rows[c.flag]
        assert c.unit in row[1], (c.flag, row)
        if c.json_key:
            assert c.json_key in row[3], (c.flag, row)
        for a in c.aliases:
            assert a in row[4], (c.flag, a, row)
    for schema, spec in vocab.JSON_SCHEMAS.items():
        for k in spec["required"]:
            assert f"`{k}`" in m.group(1), (schema, k)


def test_run_metrics_are_one_object_in_hil_and_the_main_job():
    """A run of the crane is reported with the same keys by ``hil run --json`` (each run of
    the scenario) and by the main job's summary (``hil.e2e_run.swing_metrics``): per-link lists."""
    import numpy as np

    from hil import cli as hil_cli
    from hil import e2e_run
    from hil.closed_loop import run_scenario
    from hil.scenarios import load_scenario

    doc = hil_cli._metrics_json(run_scenario(load_scenario("paper-trapezoid")))
    for run in [doc["unshaped"], doc["shaped"], *doc["extra"]]:
        _check(run, "run")
        assert len(run["peak_deg"]) == len(run["residual_deg"]) == 2
    _no_old_keys(doc)
    n = 400
    t = np.arange(n) * 0.005
    cmd = np.where((t > 0.1) & (t < 1.0), 10000, 0).astype(np.int16)
    theta = np.stack([np.sin(7 * t), 0.5 * np.sin(17 * t)], axis=1)
    m = e2e_run.swing_metrics({"t_s": t, "x_m": np.cumsum(cmd) * 1e-6, "theta_deg": theta}, cmd)
    _check(m, "run")
    # the residual is measured after the last nonzero command, link by link
    after = t > t[np.flatnonzero(cmd)[-1]]
    assert m["residual_deg"][1] <= 0.5 + 1e-12 and m["residual_deg"][0] <= np.abs(theta[after, 0]).max() + 1e-12


def test_hil_help_lists_every_exit_code_it_defines(capsys):
    """``python -m hil --help`` names each ``EXIT_*`` code of hil.cli (130 was missing)."""
    import hil.cli as cli

    text = " ".join(_help(capsys, "hil", []).split())
    codes = {name: int(v) for name, v in vars(cli).items() if name.startswith("EXIT_") and isinstance(v, int)}
    assert len(codes) >= 5
    for name, code in codes.items():
        assert re.search(rf"\b{code} [a-z]", text), (name, code)
