"""docs/crane-file.md, "From a crane file to a flashed table": the user's crane from its file to
modes, bands, design, check, plot, a table flashed on the emulated (native) board and a HIL run,
running exactly the documented commands in-process (from a scratch directory that sees the
repository's docs/), checking each documented output line against what the command prints,
and then that the flashed table is the designed one and the HIL residual is reported."""
from __future__ import annotations

import io
import json
import re
import shlex
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
DOC = REPO / "docs" / "crane-file.md"
#: each documented command's exit code (docs/cli.md); every other one is 0
EXPECTED_CODE = {"--dry-run": 7}


def _steps() -> list[tuple[list[str], list[str]]]:
    text = DOC.read_text(encoding="utf-8")
    section = text.split("## From a crane file to a flashed table", 1)[1].split("\n## ", 1)[0]
    steps: list[tuple[list[str], list[str]]] = []
    for block in re.findall(r"```console\n(.*?)```", section, re.S):
        for line in block.splitlines():
            if line.startswith("$ "):
                steps.append((shlex.split(line[2:]), []))
            elif line.strip():
                steps[-1][1].append(line.strip())
    return steps


def _run(argv: list[str]) -> tuple[int, str]:
    assert argv[:2] == ["python", "-m"], argv
    module, args = argv[2], argv[3:]
    if module == "host.design_and_flash":
        from host.design_and_flash import main
        out, err = io.StringIO(), io.StringIO()
        code = main(args, out=out, err=err)
        return code, out.getvalue() + err.getvalue()
    import contextlib
    mains = {"plant": "plant.cli", "shapers": "shapers.cli", "hil": "hil.cli"}
    mod = __import__(mains[module], fromlist=["main"])
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = mod.main(args)
    return code, out.getvalue() + err.getvalue()


def test_the_walkthrough_runs_as_documented(tmp_path, monkeypatch):
    (tmp_path / "docs").symlink_to(REPO / "docs")
    monkeypatch.chdir(tmp_path)
    steps = _steps()
    modules = [argv[2] for argv, _ in steps]
    assert {"plant", "shapers", "host.design_and_flash", "hil"} <= set(modules)
    outputs = {}
    for argv, documented in steps:
        code, printed = _run(argv)
        expected = next((c for flag, c in EXPECTED_CODE.items() if flag in argv), 0)
        assert code == expected, f"{shlex.join(argv)} -> exit {code}:\n{printed}"
        lines = [ln.strip() for ln in printed.splitlines()]
        for want in documented:
            assert want in lines, f"{shlex.join(argv)}: documented line not printed: {want!r}\n{printed}"
        outputs[shlex.join(argv)] = printed

    # the table flashed (written, read back, committed and confirmed active) ...
    flash = next(o for c, o in outputs.items() if "--port emulated" in c)
    assert "active: sequence" in flash
    taps = [tuple(map(int, t.split(":"))) for t in
            re.search(r"taps \(delay ticks: gain Q15\): (.*)", flash).group(1).split(", ")]
    delays = np.array([d for d, _ in taps])
    gains = np.array([g for _, g in taps])
    assert gains.sum() == 32768 and delays[0] == 0
    # ... is the table the HIL designed for the same crane file and ran in the loop ...
    metrics = json.loads((tmp_path / "hil-out" / "hook-and-beam" / "metrics.json").read_text())
    assert metrics["design"]["table"]["delays_ticks"] == delays.tolist()
    assert metrics["design"]["table"]["gains_q"] == gains.tolist()
    # ... and shapers' design of it, on the same 5 ms grid (gains to Q15 rounding)
    sh = json.loads((tmp_path / "hook-and-beam-shaper.json").read_text())
    assert np.rint(np.array(sh["times_s"]) / 0.005).astype(int).tolist() == delays.tolist()
    assert np.allclose(np.array(sh["amplitudes"]) * 32768, gains, atol=40)
    # the HIL residual is reported per link, and the shaped one is the smaller
    # (the % is of the unshaped run through the same gate, docs/hil.md)
    for deg, pct, unshaped_deg, raw_deg in zip(metrics["residual_deg"], metrics["residual_pct"],
                                               metrics["unshaped_gated"]["residual_deg"],
                                               metrics["unshaped"]["residual_deg"]):
        assert 0 <= deg < 0.1 * unshaped_deg and deg < 0.1 * raw_deg
        assert pct == pytest.approx(100 * deg / unshaped_deg)
    assert metrics["passed"] is True
    assert (tmp_path / "hook-and-beam-shaper.png").stat().st_size > 0
