"""host.actuator: the compensation block inverts the crane file's valve, and the design respects
the rate limit (or says that it cannot)."""
import numpy as np
import pytest

from hil.firmware import Firmware
from host import table as tb
from host.actuator import (RateLimitInfeasible, compensation_block, max_part_q15, respect_rate_limit)
from plant import preset
from plant.actuator import Actuator
from shapers import Band, convolve, quantize, zvd
from shapers.core import worst_vibration

FS = 32767


def test_the_block_inverts_the_valve_past_its_band():
    valve = preset("hydraulic").actuator.replace(hysteresis_frac=0.0)
    b = compensation_block(valve, 5000)
    fw = Firmware()
    fw.load_table(tb.encode_set([([0], [32768])], qualify_ticks=0, sequence=2, actuators=[b]))
    ys = [int(v) for v in np.linspace(-FS, FS, 301)]
    out = []
    for y in ys:                                  # one at a time, slow enough for the rate limit
        for _ in range(40):
            fw.joystick(y)
            fw.tick()
        out.append(fw.axis_output(0))
    flow = valve.replace(rate_limit_fps=float("inf")).static_flow(np.array(out) / FS)
    want = np.array(ys) / FS
    big = np.abs(want) >= 0.01                    # engaged: the flow asked for, to Q15 rounding,
    reach = np.where(want > 0, valve.gain_pos, valve.gain_neg) >= np.abs(want)   # where the valve can
    assert np.abs(flow[big & reach] - want[big & reach]).max() < 3.0 / FS
    assert np.all(np.abs(flow[~reach]) == pytest.approx(valve.gain_neg))          # full spool beyond
    from host.actuator import RELEASE_FRAC
    assert np.all(flow[np.abs(want) < RELEASE_FRAC] == 0.0)   # released: the band swallows it


def test_a_valve_the_firmware_cannot_express_is_refused():
    with pytest.raises(ValueError, match="rate_q15_per_tick"):
        compensation_block(Actuator(rate_limit_fps=1.0), 5000)        # 1 s of travel > max_full_travel_us
    with pytest.raises(ValueError, match="scale_pos_q15"):
        compensation_block(Actuator(gain_pos=0.5), 5000)              # a scale of 2.0 > scale_max_q15


def _shaped_full_step(delays, gains, block):
    fw = Firmware()
    fw.load_table(tb.encode_set([(delays, gains)], qualify_ticks=0, sequence=2, actuators=[block]))
    out = []
    for _ in range(delays[-1] + 40):
        fw.joystick(FS)
        fw.tick()
        out.append((fw.axis_command(0), fw.axis_output(0)))
    return np.array(out)


def test_smoothed_shaper_meets_the_rate_and_keeps_its_insensitivity():
    sh = convolve(zvd(0.6), zvd(1.7))
    q = quantize(sh, 0.005, 15)
    b = tb.ActuatorBlock(scale_pos_q15=30000, scale_neg_q15=31000, engage_q15=300, release_q15=100,
                         rate_q15_per_tick=3000)
    d, g, length = respect_rate_limit(q.delays_ticks, q.gains_q, 3000, 31000, max_taps=32, ring_ticks=1024)
    assert length > 1 and sum(g) == 32768 and max_part_q15(g, d, 31000) <= 3000
    assert max_part_q15(q.gains_q, q.delays_ticks, 31000) > 3000
    # every tick's change of the compensated command of a full step is within the rate, so the
    # firmware's rate limit never acts: the output is the command mapped (no lag behind it)
    run = _shaped_full_step(d, g, b)
    assert np.array_equal(run[:, 1], (run[:, 0] * 30000 + 16384) >> 15)    # never clipped by the rate
    assert np.abs(np.diff(np.concatenate([[0], run[:, 1]]))).max() <= 3000
    # the unsmoothed taps would have been clipped: their output lags their command
    run = _shaped_full_step([int(v) for v in q.delays_ticks], [int(v) for v in q.gains_q], b)
    assert not np.array_equal(run[:, 1], (run[:, 0] * 30000 + 16384) >> 15)
    # V of the smoothed taps never above the original's on the bands (the boxcar's V <= 1)
    from shapers.quantize import QuantizedShaper
    nq = QuantizedShaper(np.array(d), np.array(g), 0.005, 15, None)
    for band in (Band(0.5, 0.7), Band(1.5, 1.9)):
        assert worst_vibration(nq.as_shaper(), band) <= worst_vibration(q.as_shaper(), band) + 1e-3


def test_no_smoothing_fits_is_reported():
    sh = convolve(zvd(0.6), zvd(1.7))
    q = quantize(sh, 0.005, 15)
    with pytest.raises(RateLimitInfeasible, match="max 9"):
        respect_rate_limit(q.delays_ticks, q.gains_q, 400, 32768, max_taps=9, ring_ticks=1024)


def test_design_and_flash_reports_an_infeasible_rate_limit(tmp_path):
    import io

    from host.design_and_flash import ExitCode, main
    crane = tmp_path / "slow.toml"
    text = open("plant/presets/hydraulic.toml").read().replace("rate_limit_fps = 12.5", "rate_limit_fps = 2.5")
    assert text.count("rate_limit_fps = 2.5") == 1
    crane.write_text(text)
    out, err = io.StringIO(), io.StringIO()
    code = main(["--crane", str(crane), "--dry-run", "--max-taps", "16"], out=out, err=err)
    assert code == ExitCode.INFEASIBLE
    assert err.getvalue().count("\n") == 1 and "rate limit" in err.getvalue() and "max 16" in err.getvalue()
