"""The radio ISR's cost for XBee I/O sample frames on the LPC1768 image under Unicorn: the
byte that completes a frame decodes it, converts the ADC reading and runs the accept path;
even the largest I/O frame stays far below one byte time of the radio UART (115200 baud at
96 MHz: 10 bits x 96e6 / 115200 = 8333 cycles), and the board's output is the written rule's
value for the table's calibration (host.adc_joystick.adc_to_q15). Cycles are Unicorn's
estimate (instructions only), exact and repeatable."""
import shutil

import pytest

from hil.timing import FirmwareMachine, ensure_lpc1768_elf
from host import adc_joystick as aj
from host import table as tb
from host import wire, xbee

REMOTE = 0x0013A20040A1B201
CAL = (501, 427)
BYTE_CYCLES = 10 * wire.BOARD_FACTS["LPC1768"].clock_hz // 115200


@pytest.fixture(scope="module")
def machine():
    if shutil.which("arm-none-eabi-gcc") is None:
        pytest.fail("arm-none-eabi-gcc not found: run scripts/setup.sh (apt gcc-arm-none-eabi)")
    m = FirmwareMachine(ensure_lpc1768_elf())
    m.setup(tb.encode_table([0], [32768], qualify_ticks=0, adc_centre_lsb=CAL[0], adc_span_lsb=CAL[1],
                            sequence=1))
    assert m.request("PAIR_SET", addr64=REMOTE)["status"] == 0
    m.tick()
    return m


def _feed(m: FirmwareMachine, samples: xbee.IoSamples, src: int = REMOTE) -> int:
    worst = 0
    for b in xbee.encode_frame(xbee.RxIo64(src, 0x28, 0, samples.to_bytes()).to_bytes(), 2):
        worst = max(worst, m.cpu.call("fw_device_radio_byte", m.dev, b).cycles)
    m.tick()
    return worst


def test_one_sample_frame(machine):
    worst = _feed(machine, xbee.IoSamples(mask=(1 << 9) | 0b110, dio=(0,), adc=((900,),)))
    assert machine.output() == int(aj.adc_to_q15(900, *CAL))
    assert worst < BYTE_CYCLES / 10


def test_the_largest_frame_and_a_foreign_one(machine):
    mask = (0x3F << 9) | 0b110                      # six ADC channels, 7 samples: 101 bytes
    big = xbee.IoSamples(mask=mask, dio=(0,) * 7, adc=tuple((100 + i, 1, 2, 3, 4, 5) for i in range(7)))
    worst = _feed(machine, big)
    assert machine.output() == int(aj.adc_to_q15(106, *CAL))   # the newest sample's A0
    assert worst < BYTE_CYCLES / 4
    foreign = machine.counter(wire.COUNTERS["radio_foreign"])
    _feed(machine, xbee.IoSamples(mask=(1 << 9) | 0b110, dio=(0,), adc=((900,),)), src=REMOTE ^ 1)
    assert machine.counter(wire.COUNTERS["radio_foreign"]) == foreign + 1
    assert machine.output() == int(aj.adc_to_q15(106, *CAL))   # unchanged by the foreign frame
