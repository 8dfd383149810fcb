"""A native library built with another ring (hil.firmware.build_library(ring_ticks), its own tree
via crane_shaper.build.ensure_built(sizes=...)): the main job's replay and bench/envelope.py run a
board's 4096-tick tables on it. The variant holds a delay the build's 1024-tick ring refuses, and
both report their ring in INFO."""
from __future__ import annotations

from hil.firmware import Firmware, build_library, load_library
from host import table as tb
from host import wire

BUILD_RING = int(wire.SPEC["build"]["ring_ticks"])
BOARD_RING = next(int(b["ring_ticks"]) for b in wire.SPEC["boards"] if b["name"] == "LPC1768")


def test_a_variant_library_has_the_ring_it_was_built_with():
    assert BOARD_RING > BUILD_RING
    path = build_library(BOARD_RING)
    assert path != build_library() and path.is_file()
    long = tb.encode_table([0, BOARD_RING - 1], [16384, 16384], qualify_ticks=0, link_timeout_ticks=20,
                           sequence=1)
    variant = Firmware(lib=load_library(path))
    default = Firmware()
    assert variant.request("INFO")[1]["ring_ticks"] == BOARD_RING
    assert default.request("INFO")[1]["ring_ticks"] == BUILD_RING
    assert variant.validate(long) == 0
    assert default.validate(long) == wire.ERRORS["DELAY_TOO_LONG"]
