"""docs/cli.md's exit-code tables against the code: named constants, returned integers, behaviour.

For each ``## `python -m MODULE``` section, the rows ``| code | constant | meaning |`` must be
exactly the module's own constants (``EXIT_*`` or ``ExitCode``), plus unnamed rows for integers
the module returns literally; every integer the module's entry points return must be documented;
and each CLI, run with a bad argument (and where cheap into other outcomes), exits with the code
the table gives.
"""
from __future__ import annotations

import ast
import importlib
import inspect
import io
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "cli.md"

# command module -> module holding its main() and constants
CLI_MODULES = {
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


def doc_tables() -> dict[str, list[tuple[int, str, str]]]:
    """{command module: [(code, constant or '', meaning)]} from docs/cli.md."""
    out: dict[str, list[tuple[int, str, str]]] = {}
    current = None
    in_codes = False
    for line in DOC.read_text(encoding="utf-8").splitlines():
        m = re.match(r"^## `python -m (\S+)`\s*$", line)
        if m:
            current, in_codes = m.group(1), False
            out[current] = []
            continue
        if current is None:
            continue
        if re.match(r"^\| code \| constant \| meaning \|$", line):
            in_codes = True
            continue
        if in_codes:
            row = re.match(r"^\| (\d+) \| (`[A-Za-z_.]+`|-) \| (.+) \|$", line)
            if row:
                out[current].append((int(row.group(1)), row.group(2).strip("`").replace("-", ""),
                                     row.group(3)))
            elif not line.startswith("| ---"):
                in_codes = False
    return out


def named_constants(mod) -> dict[str, int]:
    """The module's exit-code names: EXIT_* ints, or ExitCode members as 'ExitCode.NAME'."""
    if hasattr(mod, "ExitCode"):
        return {f"ExitCode.{c.name}": int(c) for c in mod.ExitCode}
    return {k: v for k, v in vars(mod).items() if k.startswith("EXIT_") and isinstance(v, int)
            and not isinstance(v, bool)}


def returned_codes(mod) -> set[int]:
    """Integers returned by the entry points (main, cmd_*, _cmd_*), resolving names via the module,
    and the codes of the module's exception table ``EXIT_CODES`` (exception, code, message) if it
    has one (main returns the code of the row an exception matches)."""
    tree = ast.parse(inspect.getsource(mod))

    def value(node) -> set[int]:
        if isinstance(node, ast.Constant) and isinstance(node.value, int) and not isinstance(node.value, bool):
            return {node.value}
        if isinstance(node, ast.IfExp):
            return value(node.body) | value(node.orelse)
        if isinstance(node, ast.Name) and isinstance(getattr(mod, node.id, None), int):
            return {int(getattr(mod, node.id))}
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "ExitCode":
            return {int(getattr(mod.ExitCode, node.attr))}
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "int" and node.args:
            return value(node.args[0])
        return set()

    codes: set[int] = {int(code) for _, code, _ in getattr(mod, "EXIT_CODES", ())}
    for fn in ast.walk(tree):
        if isinstance(fn, ast.FunctionDef) and (fn.name == "main" or fn.name.startswith(("cmd_", "_cmd_"))):
            for node in ast.walk(fn):
                if isinstance(node, ast.Return) and node.value is not None:
                    codes |= value(node.value)
    return codes


TABLES = doc_tables()


def test_every_cli_has_a_section():
    assert set(TABLES) == set(CLI_MODULES)
    for name, rows in TABLES.items():
        codes = [c for c, _, _ in rows]
        assert codes and codes == sorted(set(codes)), name
        assert 0 in codes and 2 in codes, name  # success and bad input everywhere


@pytest.mark.parametrize("cli", sorted(CLI_MODULES))
def test_table_matches_constants_and_returns(cli):
    mod = importlib.import_module(CLI_MODULES[cli])
    rows = TABLES[cli]
    consts = named_constants(mod)
    documented_named = {name: code for code, name, _ in rows if name}
    assert documented_named == consts, f"{cli}: documented constants differ from the module's"
    returned = returned_codes(mod)
    assert returned, cli
    codes = {code for code, _, _ in rows}
    assert returned <= codes, f"{cli} returns undocumented codes {sorted(returned - codes)}"
    for code, name, _ in rows:
        if not name:  # an unnamed row must be a literal the module returns (2 also = argparse usage)
            assert code in returned or code == 2, f"{cli}: documented code {code} is never returned"


def test_design_and_flash_meanings_are_its_exit_code_docs():
    from host.design_and_flash import EXIT_CODE_DOCS, ExitCode
    rows = {name: meaning for _, name, meaning in TABLES["host.design_and_flash"]}
    assert rows == {f"ExitCode.{c.name}": EXIT_CODE_DOCS[c] for c in ExitCode}


def test_design_and_flash_maps_an_exception_to_every_failure_code():
    from host.design_and_flash import EXIT_CODES, ExitCode
    assert {code for _, code, _ in EXIT_CODES} == set(ExitCode) - {ExitCode.OK}
    # a row never shadows a later one: no class is a subclass of an earlier row's class
    classes = [cls for cls, _, _ in EXIT_CODES]
    for i, later in enumerate(classes):
        assert not any(issubclass(later, earlier) for earlier in classes[:i]), later


def test_flash_firmware_meanings_are_its_exit_code_docs():
    from host.flash_firmware import EXIT_CODE_DOCS, ExitCode
    rows = {name: meaning for _, name, meaning in TABLES["host.flash_firmware"]}
    assert rows == {f"ExitCode.{c.name}": EXIT_CODE_DOCS[c] for c in ExitCode}


def test_flash_firmware_maps_an_exception_to_every_failure_code():
    from host.flash_firmware import EXIT_CODES, ExitCode
    assert {code for _, code, _ in EXIT_CODES} == set(ExitCode) - {ExitCode.OK}
    classes = [cls for cls, _, _ in EXIT_CODES]
    for i, later in enumerate(classes):
        assert not any(issubclass(later, earlier) for earlier in classes[:i]), later


def test_dashboard_meanings_are_its_exit_code_docs():
    from host.dashboard.cli import EXIT_CODE_DOCS, EXIT_CODES, ExitCode
    rows = {name: meaning for _, name, meaning in TABLES["host.dashboard"]}
    assert rows == {f"ExitCode.{c.name}": EXIT_CODE_DOCS[c] for c in ExitCode}
    assert {code for _, code, _ in EXIT_CODES} == set(ExitCode) - {ExitCode.OK}
    classes = [cls for cls, _, _ in EXIT_CODES]
    for i, later in enumerate(classes):
        assert not any(issubclass(later, earlier) for earlier in classes[:i]), later


def test_ei_damping_limits_in_doc_are_the_code_constants():
    from shapers.closed import EI_MAX_DAMPING
    text = DOC.read_text(encoding="utf-8")
    for kind, z in EI_MAX_DAMPING.items():
        assert f"| `{kind}` | z <= {z:.3f} |" in text


# --------------------------------------------------------------------------------------------
# behaviour


def _call(main, argv, **kw) -> int:
    try:
        return int(main(argv, **kw))
    except SystemExit as exc:  # argparse
        return int(exc.code)


@pytest.mark.parametrize("cli", sorted(CLI_MODULES))
def test_unknown_option_exits_2(cli, capsys):
    mod = importlib.import_module(CLI_MODULES[cli])
    assert _call(mod.main, ["--no-such-option"]) == 2
    capsys.readouterr()


def test_shapers_codes(tmp_path, capsys):
    from shapers import cli
    f = tmp_path / "zv.json"
    assert _call(cli.main, ["design", "zv", "--freq", "1.0", "-o", str(f)]) == cli.EXIT_OK
    assert _call(cli.main, ["check", str(f), "--band", "0.5:1.5", "--vtol", "0.01"]) == cli.EXIT_CHECK_FAILED
    assert _call(cli.main, ["design", "direct", "--band", "1:1", "--impulses", "3"]) == cli.EXIT_BAD_INPUT
    assert _call(cli.main, ["design", "direct", "--modes", "1.17,3.75", "--insensitivity", "0.4",
                            "--impulses", "2"]) == cli.EXIT_INFEASIBLE
    assert _call(cli.main, ["design", "ei", "--freq", "1", "--damping", "0.75"]) == cli.EXIT_DESIGN_FAILED
    capsys.readouterr()


def test_plant_codes(capsys):
    from plant import cli
    assert _call(cli.main, ["modes"]) == 0
    assert _call(cli.main, ["modes", "/no/such/crane.toml"]) == 2
    assert "crane" in capsys.readouterr().err


def test_hil_bad_scenario(capsys):
    from hil import cli
    assert _call(cli.main, ["run", "no-such-scenario"]) == cli.EXIT_BAD_INPUT
    assert "scenario" in capsys.readouterr().err


def test_e2e_run_codes(tmp_path):
    from hil import e2e_run
    out, err = io.StringIO(), io.StringIO()
    assert _call(e2e_run.main, ["--insensitivity", "-1", "-o", str(tmp_path)], out=out, err=err) \
        == e2e_run.EXIT_USAGE
    assert _call(e2e_run.main, ["--port", str(tmp_path / "no-such-tty"), "-o", str(tmp_path)],
                 out=out, err=err) == e2e_run.EXIT_UNAVAILABLE


def test_design_and_flash_codes():
    from host import design_and_flash as daf
    out, err = io.StringIO(), io.StringIO()
    assert _call(daf.main, ["--vtol", "2", "--dry-run"], out=out, err=err) == daf.ExitCode.BAD_ARGUMENTS
    assert _call(daf.main, ["--modes", "1.17,3.75", "--insensitivity", "0.4", "--max-taps", "3", "--dry-run"],
                 out=out, err=err) == daf.ExitCode.INFEASIBLE
    assert "best worst-case V" in err.getvalue()


def test_flash_firmware_codes(tmp_path):
    from host import flash_firmware as ff
    out, err = io.StringIO(), io.StringIO()
    bad = tmp_path / "bad.bin"
    bad.write_bytes(b"\x00" * 64)                       # the vector table sums to 0 but SP is 0
    assert _call(ff.main, ["--image", str(bad), "--dry-run"], out=out, err=err) == ff.ExitCode.BAD_IMAGE
    assert _call(ff.main, ["--keep-table", "--via", "drive"], out=out, err=err) == ff.ExitCode.BAD_ARGUMENTS
    assert _call(ff.main, ["--image", str(bad), "--drive", str(tmp_path)], out=out,
                 err=err) == ff.ExitCode.BAD_IMAGE
    assert "stack pointer" in err.getvalue()


def test_link_emulator_codes(capsys):
    from host import link_emulator
    assert _call(link_emulator.main, ["--burst", "1,2,3"]) == 2
    capsys.readouterr()
    # a normal run installs signal handlers: in a child process
    r = subprocess.run([sys.executable, "-m", "host.link_emulator", "--duration", "0.2"], cwd=ROOT,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout.split("counters ", 1)[1])  # it printed its counters


def test_joystick_codes(tmp_path, capsys):
    from host import joystick
    assert _call(joystick.main, ["--port", str(tmp_path / "tty"), "--rate-hz", "0"]) == 2
    assert _call(joystick.main, ["--port", str(tmp_path / "no-such-tty"), "--duration", "0.1",
                                 "--dest64", "0013A20040A1B202"]) == 3
    assert _call(joystick.main, ["--port", str(tmp_path / "no-such-tty"),
                                 "--pairing", str(tmp_path / "none.json")]) == 2   # no destination
    capsys.readouterr()
