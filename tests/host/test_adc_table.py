"""The XBee ADC joystick's calibration in the table from the host side: design_and_flash's
--adc-centre-lsb/--adc-span-lsb reach the encoded table, and a calibration the firmware would
refuse (BAD_ADC_CAL) is a one-line usage error (exit 2) before anything is designed or sent."""
from __future__ import annotations

import io
import json

import pytest

from host import table as tb
from host.design_and_flash import ExitCode, main

SPEC = ("--modes", "1.1", "--dry-run", "--json")


def run_cli(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    code = main(list(argv), out=out, err=err)
    return code, out.getvalue(), err.getvalue()


def test_calibration_reaches_the_table():
    code, out, _ = run_cli(*SPEC, "--adc-centre-lsb", "501", "--adc-span-lsb", "427")
    assert code == ExitCode.OK
    d = json.loads(out)
    assert (d["adc_centre_lsb"], d["adc_span_lsb"]) == (501, 427)
    code, out, _ = run_cli(*SPEC)
    assert (json.loads(out)["adc_centre_lsb"], json.loads(out)["adc_span_lsb"]) == (0, 0)


def test_the_encoded_table_carries_it_and_validates():
    from host.design import default_limits, design, DesignSpec
    from shapers import Band

    d = design(DesignSpec((Band(1.0, 1.2),), 0.05, "test"), default_limits(None))
    t = d.with_table(adc_centre_lsb=501, adc_span_lsb=427).encode(sequence=3)
    h = tb.decode_table(t)
    assert (h["adc_centre_lsb"], h["adc_span_lsb"]) == (501, 427)
    assert tb.validate_table(t, d.tick_us) == 0


@pytest.mark.parametrize("centre, span", [(501, 600), (512, 63), (512, 0), (0, 64), (1000, 100)])
def test_a_refused_calibration_is_one_line_exit_2(centre, span):
    code, out, err = run_cli(*SPEC, "--adc-centre-lsb", str(centre), "--adc-span-lsb", str(span))
    assert code == ExitCode.BAD_ARGUMENTS == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ADC calibration") and "Traceback" not in err
    assert json.loads(out) == {"error": "BAD_ARGUMENTS", "exit_code": 2, "message": lines[0][len("error: "):]}
