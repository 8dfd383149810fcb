"""host.wire's multi-axis and rope-length codec at its exact bounds, and the board facts issue 16
added (survivors of host/wire.py's mutation run): 1..JOY_MAX_AXES values, rope_mm 0..65535, a
telemetry sample's tail of whole axes, BOARD_FAULTS and the radio module's real rate."""
from __future__ import annotations

import pytest

from host import wire


def test_a_sample_carries_one_to_the_most_axes_and_no_more():
    n = wire.JOY_MAX_AXES
    assert n == 8                                          # wire.json radio.joystick_max_axes
    values = list(range(-n, 0))
    s = wire.decode_joystick_sample(wire.encode_joystick(3, values))
    assert list(s.values) == values and len(s.values) == n
    one = wire.decode_joystick_sample(wire.encode_joystick(3, 77))
    assert one.values == (77,)
    with pytest.raises(ValueError, match="1..8"):
        wire.encode_joystick(3, values + [0])
    with pytest.raises(ValueError, match="1..8"):
        wire.encode_joystick(3, [])
    data = bytearray(wire.encode_joystick(3, values))
    axes_at = wire.field_offsets(wire.SPEC["radio"]["joystick_payload"])["axes"]
    assert data[axes_at] == n
    data[axes_at] = n + 1                                  # more axes than a sample may carry
    with pytest.raises(wire.WireError, match="axes 9 outside 1..8"):
        wire.decode_joystick_sample(bytes(data))


def test_rope_length_bounds_are_inclusive():
    for mm in (0, 1, 65534, 65535):
        s = wire.decode_joystick_sample(wire.encode_joystick(9, 100, rope_mm=mm))
        assert s.rope_mm == mm
    for mm in (-1, 65536):
        with pytest.raises(ValueError, match="rope_mm"):
            wire.encode_joystick(9, 100, rope_mm=mm)


def test_board_facts_of_issue_16():
    assert wire.BOARD_FAULTS == {"CLOCK": 1}               # bit 0 (wire.json board_faults)
    assert wire.RADIO_UART_BAUD == pytest.approx(16_000_000 / 144, rel=1e-15)   # 111,111.1 baud
    assert wire.BOARD_FACTS["LPC1768"].fault_baud == 57600
    assert (wire.COMMIT_REST_WAIT_US, wire.COMMIT_FLASH_MAX_US) == (2_000_000, 1_000_000)
