"""Encoder, decoder and validator of the taps table ("constants table") defined in wire.json.

The layout (header fields, tap fields, CRC-32) is read from ``firmware/spec/wire.json`` through
:mod:`host.wire`; :func:`validate_table` applies the same checks, in the same order, as the
firmware's ``fw_table_validate`` (tests compare the two through the shared library).

Validation order (first failing check wins):
  1. shorter than the header                         -> BAD_LENGTH
  2. magic                                           -> BAD_MAGIC
  3. layout version                                  -> BAD_VERSION
  4. num_taps 0 or above max_taps                    -> TOO_MANY_TAPS
  5. length != header + 4 * num_taps + 4             -> BAD_LENGTH
  6. CRC-32                                          -> BAD_CRC
  7. a flag bit outside table.flags                  -> BAD_FLAGS
  8. sample_period_us != device tick                 -> BAD_PERIOD
  9. delays not 0, strictly increasing               -> BAD_DELAYS
 10. last delay >= ring_ticks                        -> DELAY_TOO_LONG
 11. gains do not sum to exactly 32768               -> BAD_GAIN_SUM
 12. link timeout above link.max_timeout_us, or not
     below a nonzero qualify_ticks                   -> BAD_LINK_TIMEOUT

Example::

    >>> from host.table import encode_table, decode_table, validate_table
    >>> t = encode_table([0, 100], [16384, 16384], qualify_ticks=100, sequence=3)
    >>> decode_table(t)["delays_ticks"], validate_table(t, 5000)
    ([0, 100], 0)
"""
from __future__ import annotations

import struct
from typing import Any, Callable, Mapping, Sequence

from host import wire

__all__ = ["encode_table", "decode_table", "validate_table", "table_crc", "send_table", "table_size", "TableError",
           "HEADER_SIZE", "TAP_SIZE", "CRC_SIZE", "GAIN_ONE_Q15", "MAGIC", "LAYOUT_VERSION",
           "DEFAULT_MAX_TAPS", "DEFAULT_RING_TICKS"]

_T = wire.SPEC["table"]
HEADER_SIZE: int = _T["header_size"]
TAP_SIZE: int = _T["tap_size"]
CRC_SIZE: int = _T["crc_size"]
GAIN_ONE_Q15: int = _T["gain_one_q15"]
MAGIC: int = _T["magic"]
LAYOUT_VERSION: int = _T["layout_version"]
#: The build defaults (CRANE_MAX_TAPS, CRANE_RING_TICKS, wire.json "build"); a device reports its own in INFO.
DEFAULT_MAX_TAPS: int = wire.BUILD_MAX_TAPS
DEFAULT_RING_TICKS: int = wire.BUILD_RING_TICKS
_ERR = wire.ERRORS
_KNOWN_FLAGS = sum(wire.TABLE_FLAGS.values())


class TableError(wire.WireError):
    """A table image fails validation; ``.code`` is the wire.json error code, ``.name`` its name."""

    def __init__(self, code: int, detail: str = "") -> None:
        self.code = int(code)
        self.name = wire.error_name(code)
        super().__init__(f"table invalid: {self.name}" + (f" ({detail})" if detail else ""))


def table_crc(data: bytes) -> int:
    """The table's own CRC-32: over every byte before its CRC field. COMMIT names the staged
    table by this value (a CRC over all bytes would be the same residue for every valid table).
    Example: ``table_crc(t) == int.from_bytes(t[-4:], "little")`` for a well-formed table ``t``."""
    if len(data) < CRC_SIZE:
        raise ValueError(f"table: {len(data)} bytes is shorter than its CRC field")
    return wire.crc32(bytes(data[:-CRC_SIZE]))


def send_table(request: Callable[..., Mapping[str, Any]], table: bytes,
               chunk_bytes: int) -> Mapping[str, Any]:
    """Stage ``table`` with WRITE_TABLE chunks of ``chunk_bytes`` and COMMIT it, through
    ``request(name, **fields) -> reply fields`` (an in-process device: the ctypes firmware,
    the firmware under Unicorn). Returns the COMMIT reply; RuntimeError names a refused step.
    (``host.device.Device`` does the same over a serial port, with retries and read-back.)"""
    if chunk_bytes < 1:
        raise ValueError(f"chunk_bytes must be >= 1, got {chunk_bytes}")
    for off in range(0, len(table), chunk_bytes):
        rep = request("WRITE_TABLE", offset=off, data=bytes(table[off:off + chunk_bytes]))
        if rep["status"] != 0:
            raise RuntimeError(f"WRITE_TABLE at {off} refused: {wire.error_name(rep['status'])}")
    rep = request("COMMIT", length=len(table), crc32=table_crc(table))
    if rep["status"] != 0:
        raise RuntimeError(f"COMMIT refused: {wire.error_name(rep['status'])}")
    return rep


def table_size(num_taps: int) -> int:
    """Bytes of a table with ``num_taps`` taps: header + taps + CRC-32."""
    return HEADER_SIZE + TAP_SIZE * int(num_taps) + CRC_SIZE


def _header_values(data: bytes) -> dict[str, Any]:
    return wire.unpack_fields(_T["header"], data[:HEADER_SIZE])


def encode_table(delays_or_quantized: Any, *args: Any, gains_q15: Sequence[int] | None = None,
                 sample_period_us: int | None = None, qualify_ticks: int | None = None,
                 deadband_q15: int = 0, link_timeout_ticks: int | None = None,
                 sequence: int = 1, flags: int = 0) -> bytes:
    """Encode a taps table image (bytes, CRC-32 included).

    Two call forms:

    * ``encode_table(delays_ticks, gains_q15, *, sample_period_us, qualify_ticks, deadband_q15,
      link_timeout_ticks, sequence)`` with integer delays (ticks) and Q15 gains (sum 32768);
    * ``encode_table(quantized, qualify_ticks, deadband_q15, link_timeout_ticks, sequence)`` with a
      ``shapers.QuantizedShaper`` (its ``delays_ticks``, ``gains_q`` with q_bits 15, ``sample_time_s``).

    Defaults: ``sample_period_us`` from the quantized shaper or wire.json's default tick (us);
    ``link_timeout_ticks`` = wire.json's default link timeout in ticks (rounded, at least 1);
    ``qualify_ticks`` = the shaper's duration (last delay, in ticks), but at least the link timeout
    + 1 (validation needs timeout < qualify: one frame held for the timeout is no planned move),
    and 0 for a one-tap table of delay 0;
    ``deadband_q15`` 0; ``sequence`` 1. Only field ranges are checked here (ValueError naming the
    parameter); use :func:`validate_table` for the device's checks, so bad tables can be built for tests.

    >>> len(encode_table([0], [32768]))
    32
    """
    if hasattr(delays_or_quantized, "delays_ticks") and hasattr(delays_or_quantized, "gains_q"):
        q = delays_or_quantized
        if getattr(q, "q_bits", 15) != 15:
            raise ValueError(f"quantized.q_bits is {q.q_bits}; the table needs Q15 gains")
        delays = [int(d) for d in q.delays_ticks]
        gains = [int(g) for g in q.gains_q]
        names = ["qualify_ticks", "deadband_q15", "link_timeout_ticks", "sequence"]
        if len(args) > len(names):
            raise ValueError(f"too many positional arguments: at most {names}")
        given = dict(zip(names, args))
        qualify_ticks = given.get("qualify_ticks", qualify_ticks)
        deadband_q15 = given.get("deadband_q15", deadband_q15)
        link_timeout_ticks = given.get("link_timeout_ticks", link_timeout_ticks)
        sequence = given.get("sequence", sequence)
        if sample_period_us is None:
            sample_period_us = int(round(float(q.sample_time_s) * 1e6))
    else:
        delays = [int(d) for d in delays_or_quantized]
        if args:
            if len(args) > 1 or gains_q15 is not None:
                raise ValueError("gains_q15 is the only positional argument after delays_ticks")
            gains_q15 = args[0]
        if gains_q15 is None:
            raise ValueError("gains_q15 missing")
        gains = [int(g) for g in gains_q15]
    if sample_period_us is None:
        sample_period_us = wire.DEFAULT_TICK_US
    if len(delays) != len(gains):
        raise ValueError(f"delays_ticks has {len(delays)} entries, gains_q15 has {len(gains)}")
    if not 1 <= len(delays) <= 0xFFFF:
        raise ValueError(f"delays_ticks must have 1..65535 taps, got {len(delays)}")
    if link_timeout_ticks is None:
        if int(sample_period_us) == 0:
            raise ValueError("sample_period_us = 0 has no default link_timeout_ticks: give link_timeout_ticks")
        link_timeout_ticks = max(1, int(round(wire.DEFAULT_LINK_TIMEOUT_US / int(sample_period_us))))
    if qualify_ticks is None:
        qualify_ticks = max(delays)
        if qualify_ticks > 0:
            qualify_ticks = max(qualify_ticks, int(link_timeout_ticks) + 1)
    for name, v, hi in (("sample_period_us", sample_period_us, 0xFFFFFFFF), ("qualify_ticks", qualify_ticks, 0xFFFF),
                        ("deadband_q15", deadband_q15, 0xFFFF), ("link_timeout_ticks", link_timeout_ticks, 0xFFFF),
                        ("sequence", sequence, 0xFFFFFFFF), ("flags", flags, 0xFFFF)):
        if not 0 <= int(v) <= hi:
            raise ValueError(f"{name} = {v} outside 0..{hi}")
    for i, (d, g) in enumerate(zip(delays, gains)):
        if not 0 <= d <= 0xFFFF:
            raise ValueError(f"delays_ticks[{i}] = {d} outside 0..65535")
        if not 0 <= g <= 0xFFFF:
            raise ValueError(f"gains_q15[{i}] = {g} outside 0..65535")
    header = wire.pack_fields(_T["header"], {
        "magic": MAGIC, "layout_version": LAYOUT_VERSION, "num_taps": len(delays),
        "sample_period_us": int(sample_period_us), "qualify_ticks": int(qualify_ticks),
        "deadband_q15": int(deadband_q15), "link_timeout_ticks": int(link_timeout_ticks),
        "flags": int(flags), "sequence": int(sequence)})
    taps = b"".join(wire.pack_fields(_T["tap"], {"delay_ticks": d, "gain_q15": g}) for d, g in zip(delays, gains))
    body = header + taps
    return body + struct.pack("<I", wire.crc32(body))


def validate_table(data: bytes, tick_us: int, *, max_taps: int = DEFAULT_MAX_TAPS,
                   ring_ticks: int = DEFAULT_RING_TICKS) -> int:
    """The device's check of a table image: returns a wire.json error code (0 = OK).

    ``tick_us`` is the device tick in microseconds; ``max_taps`` and ``ring_ticks`` are the build's
    limits (reported by INFO). Mirrors ``fw_table_validate`` in firmware/core exactly.

    >>> validate_table(encode_table([0, 3], [1, 32767]), 5000) == 0
    True
    """
    data = bytes(data)
    if len(data) < HEADER_SIZE:
        return _ERR["BAD_LENGTH"]
    h = _header_values(data)
    if h["magic"] != MAGIC:
        return _ERR["BAD_MAGIC"]
    if h["layout_version"] != LAYOUT_VERSION:
        return _ERR["BAD_VERSION"]
    n = h["num_taps"]
    if n == 0 or n > max_taps:
        return _ERR["TOO_MANY_TAPS"]
    if len(data) != table_size(n):
        return _ERR["BAD_LENGTH"]
    (crc,) = struct.unpack_from("<I", data, len(data) - CRC_SIZE)
    if crc != wire.crc32(data[:-CRC_SIZE]):
        return _ERR["BAD_CRC"]
    if h["flags"] & ~_KNOWN_FLAGS:
        return _ERR["BAD_FLAGS"]
    if h["sample_period_us"] != tick_us:
        return _ERR["BAD_PERIOD"]
    taps = [struct.unpack_from("<HH", data, HEADER_SIZE + TAP_SIZE * i) for i in range(n)]
    delays = [d for d, _ in taps]
    if delays[0] != 0 or any(b <= a for a, b in zip(delays, delays[1:])):
        return _ERR["BAD_DELAYS"]
    if delays[-1] >= ring_ticks:
        return _ERR["DELAY_TOO_LONG"]
    if sum(g for _, g in taps) != GAIN_ONE_Q15:
        return _ERR["BAD_GAIN_SUM"]
    q, timeout = h["qualify_ticks"], h["link_timeout_ticks"]
    if timeout * tick_us > wire.MAX_LINK_TIMEOUT_US or (q > 0 and timeout >= q):
        return _ERR["BAD_LINK_TIMEOUT"]
    return _ERR["OK"]


def decode_table(data: bytes, *, check: bool = True) -> dict[str, Any]:
    """Decode a table image into a dict: the header fields, ``delays_ticks``, ``gains_q15``, ``crc32``.

    With ``check`` (default) the structure is verified first (length, magic, version, CRC) and a
    TableError (a ValueError) names the failing check; delays and gains are not judged here.
    """
    data = bytes(data)
    if len(data) < HEADER_SIZE:
        raise TableError(_ERR["BAD_LENGTH"], f"{len(data)} bytes, header alone is {HEADER_SIZE}")
    h = _header_values(data)
    n = h["num_taps"]
    if check:
        if h["magic"] != MAGIC:
            raise TableError(_ERR["BAD_MAGIC"], f"magic {h['magic']:#010x}")
        if h["layout_version"] != LAYOUT_VERSION:
            raise TableError(_ERR["BAD_VERSION"], f"layout_version {h['layout_version']}")
        if len(data) != table_size(n):
            raise TableError(_ERR["BAD_LENGTH"], f"{len(data)} bytes for {n} taps, expected {table_size(n)}")
        (crc,) = struct.unpack_from("<I", data, len(data) - CRC_SIZE)
        if crc != wire.crc32(data[:-CRC_SIZE]):
            raise TableError(_ERR["BAD_CRC"])
    elif len(data) < table_size(n):
        raise TableError(_ERR["BAD_LENGTH"], f"{len(data)} bytes for {n} taps")
    taps = [wire.unpack_fields(_T["tap"], data[HEADER_SIZE + TAP_SIZE * i:HEADER_SIZE + TAP_SIZE * (i + 1)])
            for i in range(n)]
    out: dict[str, Any] = dict(h)
    out["delays_ticks"] = [t["delay_ticks"] for t in taps]
    out["gains_q15"] = [t["gain_q15"] for t in taps]
    (out["crc32"],) = struct.unpack_from("<I", data, table_size(n) - CRC_SIZE)
    return out
