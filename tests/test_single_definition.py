"""Every number wire.json defines is defined once: no copy of it as a literal in C or Python.

The firmware's ``wire_gen.h`` is generated into the build tree and ``host/wire.py`` reads the spec,
so every other C or Python file must take these numbers from there. This test scans the project's
production sources (C with comments and strings stripped, Python by its tokens) for copies, two ways:

1. *Distinctive values* (derived from the spec, not typed here): every integer of the spec of at
   least ``DISTINCTIVE_MIN`` that is not a power of two (tick 5000 us, link timeout 100000 us, the
   table magic, the board clocks) plus the derived ones (cycles per tick, the tick in seconds).
   Any literal of such a value is a copy, except the justified ``EXCEPTIONS`` listed below.
2. *Named constants of common values* (max_taps 32, ring_ticks 1024 and the Q15 one 32768, which
   as powers of two are also buffer sizes, masks and int16 scales everywhere; SYNC, the reply bit,
   frame offsets, counter, state and command numbers, the tick rate, the link timeout): a literal
   of the value is a copy only in the context of its name: an identifier naming it bound or
   compared to the literal, a string name paired with its number, a frame buffer indexed by a
   literal, or LEN with a literal offset added.

``tests/`` and ``firmware/tests/`` are not scanned: tests pin the spec's values independently on
purpose (an accidental edit of wire.json must fail a test, which a test reading the spec could not).
"""
from __future__ import annotations

import ast
import functools
import io
import re
import tokenize
from dataclasses import dataclass
from pathlib import Path

import pytest

from host import wire

ROOT = Path(__file__).resolve().parents[1]
PY_DIRS = ("crane_shaper", "host", "hil", "shapers", "plant", "bench", "tools", "firmware/tools", "firmware/fuzz",
           "scripts")
C_DIRS = ("firmware/core", "firmware/ports", "firmware/fuzz", "hil")
DISTINCTIVE_MIN = 1000
#: Layers below host (shapers, plant) cannot import host.wire (the layering is shapers <- plant <- host
#: <- hil), and bench/tools drive them: their tick-length floats are simulation/design step defaults
#: that callers knowing a device pass explicitly. Only the float forms are exempt there.
FLOAT_EXEMPT_DIRS = ("shapers", "plant", "bench", "tools")

#: (path, value): literal occurrences that are not copies of the spec, with the reason.
EXCEPTIONS: dict[tuple[str, int | float], str] = {
    ("hil/firmware.py", 5000): "max_idle_ticks = 5000: a count of ticks to wait for idle, not the 5000 us tick",
    ("host/joystick.py", 0.005): "time.sleep(0.005): the sender's TX-status polling interval, not the device tick",
    ("firmware/ports/native/main.c", 1000000): "microseconds per second (clock and --tick-us bound), not "
                                               "link.max_timeout_us",
    ("firmware/tools/gen_wire.py", 1000000): "microseconds per second (cycles per tick), not link.max_timeout_us",
    ("firmware/core/src/fw_pair.c", 1000000): "microseconds per second (a teach-in's seconds in ticks), not "
                                              "link.max_timeout_us",
    ("host/link/module.py", 1200): "the XBee's 1200 baud (BD = 0, Digi's table), not the LPC1768's pwm_period_counts",
    ("host/link/module.py", 57600): "the XBee's 57600 baud (BD = 6, Digi's table), not the LPC1768's fault_baud",
    ("hil/emu.py", 2000000): "the emulator's default instruction limit, not serial.commit_rest_wait_us",
}


@dataclass(frozen=True)
class Literal:
    """One number literal in a source file."""

    path: str
    line: int
    text: str
    value: int | float
    source_line: str


def _spec_ints(node: object) -> set[int]:
    """Every integer anywhere in the spec (keys starting with '_' are prose)."""
    out: set[int] = set()
    if isinstance(node, bool):
        return out
    if isinstance(node, int):
        out.add(node)
    elif isinstance(node, dict):
        for k, v in node.items():
            if not str(k).startswith("_"):
                out |= _spec_ints(v)
    elif isinstance(node, list):
        for v in node:
            out |= _spec_ints(v)
    return out


@functools.lru_cache(maxsize=None)
def distinctive_values() -> dict[int | float, str]:
    """Value -> what the spec calls it, for the values any literal copy of which is flagged."""
    out: dict[int | float, str] = {v: "a wire.json integer" for v in _spec_ints(wire.SPEC)
                                   if v >= DISTINCTIVE_MIN and v & (v - 1)}
    for b in wire.BOARD_FACTS.values():
        if b.cycles_per_tick is not None:
            out[b.cycles_per_tick] = f"{b.name} cycles per tick (clock_hz x tick_us)"
        out[b.tick_us / 1e6] = f"{b.name} tick in seconds"
    out[wire.DEFAULT_TICK_US / 1e6] = "the default tick in seconds"
    return out


_C_COMMENT_OR_STRING = re.compile(r'/\*.*?\*/|//[^\n]*|"(?:\\.|[^"\\\n])*"|\'(?:\\.|[^\'\\\n])*\'', re.S)
_C_NUMBER = re.compile(r"(?<![\w.])(0[xX][0-9a-fA-F]+|\d+\.\d*(?:[eE][+-]?\d+)?|\d+(?:[eE][+-]?\d+)?)([uUlLfF]*)(?![\w.])")


def _blank(m: re.Match) -> str:
    """Replace a comment or string by spaces, keeping its newlines (so line numbers stay)."""
    return re.sub(r"[^\n]", " ", m.group(0))


def c_literals(path: str, text: str) -> list[Literal]:
    """Number literals of C source ``text`` outside comments, strings and character constants."""
    code = _C_COMMENT_OR_STRING.sub(_blank, text)
    lines = code.split("\n")
    out = []
    for i, line in enumerate(lines, 1):
        for m in _C_NUMBER.finditer(line):
            tok = m.group(1)
            if tok.lower().startswith("0x"):
                value: int | float = int(tok, 16)
            elif "." in tok or "e" in tok.lower():
                value = float(tok)
            else:
                value = int(tok, 8) if len(tok) > 1 and tok.startswith("0") else int(tok)
            out.append(Literal(path, i, m.group(0), value, line))
    return out


def py_literals(path: str, text: str) -> list[Literal]:
    """Number tokens of Python source ``text`` (docstrings and comments are not numbers)."""
    lines = text.split("\n")
    out = []
    for tok in tokenize.generate_tokens(io.StringIO(text).readline):
        if tok.type == tokenize.NUMBER and not tok.string.endswith(("j", "J")):
            value = ast.literal_eval(tok.string)
            out.append(Literal(path, tok.start[0], tok.string, value, lines[tok.start[0] - 1]))
    return out


def _context_rules() -> list[tuple[str, re.Pattern, str]]:
    """(language 'c'/'py'/'any', pattern over one code line, what it copies).

    Each pattern matches a line that binds or uses a spec number by hand in the context of its name.
    """
    rules: list[tuple[str, re.Pattern, str]] = []

    def lit(v: int) -> str:
        return rf"(?:{v}|0[xX]0*{v:X}|0[xX]0*{v:x})[uU]?\b"

    build = wire.SPEC["build"]
    for name, v in (("max_taps", build["max_taps"]), ("ring_ticks", build["ring_ticks"])):
        rules.append(("any", re.compile(rf"(?i)\b\w*{name}\w*\b\s*(?:=|==|:|\s)\s*{lit(v)}"), f"build.{name}"))
    one = wire.SPEC["table"]["gain_one_q15"]
    rules.append(("any", re.compile(rf"(?i)\bgains?\w*\b.*[^\w.]{lit(one)}"), "table.gain_one_q15"))
    ser = wire.SPEC["serial"]
    for ident, v, what in (("SYNC", ser["sync"], "serial.sync"), ("REPLY", ser["reply_bit"], "serial.reply_bit"),
                           ("ASYNC", ser["async_bit"], "serial.async_bit"), ("MAX_LEN", ser["max_len"], "serial.max_len")):
        rules.append(("any", re.compile(rf"(?i)\b\w*{ident}\w*\b\s*(?:=|==|!=|:|\s)\s*{lit(v)}"), what))
    # named enumerations: a string name paired with its number, or an identifier naming it bound to it
    groups = {"states": wire.STATES, "errors": wire.ERRORS, "boards": wire.BOARDS, "counters": wire.COUNTERS,
              "commands": wire.COMMANDS, "async": wire.ASYNC}
    for group, table in groups.items():
        for name, v in table.items():
            n = re.escape(name)
            rules.append(("any", re.compile(rf"""(?i)["']{n}["']\s*[:=]\s*{lit(v)}|\b{v}\s*:\s*["']{n}["']"""),
                          f"{group} {name} = {v}"))
            if group != "errors":  # OK = 0 is every module's exit code; errors are matched by name strings
                rules.append(("any", re.compile(rf"(?i)\b\w*(?:_|\b){n}\s*=\s*{lit(v)}(?!\s*[<>=])"),
                              f"{group} {name} = {v}"))
    # an ordered copy of the counter names
    names = wire.COUNTER_NAMES
    rules.append(("py", re.compile(rf"""["']{names[0]}["']\s*,\s*["']{names[1]}["']"""), "the counters' order"))
    rules.append(("c", re.compile(r"^\s*(?:#define\s+)?FW_COUNTER_\w+\s*(?:=\s*\w+\s*)?,?\s*$"), "the FW_COUNTER_* enum"))
    # the frame header by hand: a frame buffer indexed by a literal, LEN plus a literal
    buf = r"\b(?:frame|buf|body|data|hdr)"
    rules.append(("any", re.compile(rf"{buf}\s*\[\s*\d+[uU]?\s*[\]:]"), "a frame header offset"))
    rules.append(("any", re.compile(rf"{buf}\s*\+\s*\d+[uU]?\b"), "a frame header offset"))
    rules.append(("any", re.compile(r"\b(?:f?len|length)\s*[+-]\s*\d+[uU]?\b|\b\d+[uU]?\s*\+\s*(?:f?len|length)\b"),
                  "the frame overhead"))
    rules.append(("any", re.compile(rf"{buf}\s*\[\s*\d+[uU]?\s*\]\s*="), "a frame header field size"))
    # the tick as a rate or in milliseconds
    rate = 1e6 / wire.DEFAULT_TICK_US
    rules.append(("any", re.compile(rf"(?i)\b\w*(?:tick|rate)\w*\b\s*[:=]\s*(?:float\s*=\s*)?{rate:g}(?:\.0*)?\b"),
                  "the tick rate (Hz)"))
    ms = wire.DEFAULT_LINK_TIMEOUT_US / 1000
    rules.append(("any", re.compile(rf"(?i)link_timeout_(?:ms|s)\b[^=\n]*=\s*(?:{ms:g}(?:\.0*)?|{ms / 1000:g})\b"),
                  "the default link timeout"))
    return rules


RULES = _context_rules()
#: Files that handle the serial frame header; only there does "buffer[literal]" or "len + literal" copy it.
FRAME_FILES = ("host/wire.py", "firmware/core/src/fw_protocol.c", "firmware/core/src/fw_device.c")


_HAS_DIGIT = re.compile(r"\d")


@functools.lru_cache(maxsize=None)
def scan_file(path: str) -> tuple[str, ...]:
    """:func:`scan` of a file of the project as it is on disk (cached)."""
    return tuple(scan(path, (ROOT / path).read_text()))


def scan(path: str, text: str) -> list[str]:
    """Copies of spec numbers in one source file: one message per finding."""
    is_c = path.endswith((".c", ".h"))
    lits = c_literals(path, text) if is_c else py_literals(path, text)
    found = []
    distinct = distinctive_values()
    float_exempt = path.split("/")[0] in FLOAT_EXEMPT_DIRS
    for lt in lits:
        for v, what in distinct.items():
            if isinstance(v, float) and (float_exempt or not isinstance(lt.value, float)):
                continue
            if isinstance(v, int) and isinstance(lt.value, float):
                continue
            if lt.value == v and (path, v) not in EXCEPTIONS:
                found.append(f"{path}:{lt.line}: literal {lt.text} copies {what} ({v}): {lt.source_line.strip()}")
    code = _C_COMMENT_OR_STRING.sub(_blank, text) if is_c else _strip_py(text)
    for i, line in enumerate(code.split("\n"), 1):
        if not _HAS_DIGIT.search(line) and "FW_COUNTER_" not in line and "," not in line:
            continue  # every rule needs a number, the enum name or a list
        for lang, pat, what in RULES:
            if lang == ("py" if is_c else "c"):
                continue
            if what in ("a frame header offset", "the frame overhead", "a frame header field size") and path not in FRAME_FILES:
                continue
            if pat.search(line):
                found.append(f"{path}:{i}: copies {what}: {line.strip()}")
    return found


def _strip_py(text: str) -> str:
    """Python source with comments and docstrings blanked (other strings kept: names are matched in them)."""
    lines = text.split("\n")
    try:
        toks = list(tokenize.generate_tokens(io.StringIO(text).readline))
    except (tokenize.TokenError, SyntaxError):
        return text
    prev = tokenize.NEWLINE
    for tok in toks:
        blank = tok.type == tokenize.COMMENT or (
            tok.type == tokenize.STRING and prev in (tokenize.NEWLINE, tokenize.NL, tokenize.INDENT, tokenize.DEDENT)
            and tok.string.lstrip("rRbBuU").startswith(('"""', "'''")))
        if blank:
            (r0, c0), (r1, c1) = tok.start, tok.end
            for r in range(r0, r1 + 1):
                a = c0 if r == r0 else 0
                b = c1 if r == r1 else len(lines[r - 1])
                lines[r - 1] = lines[r - 1][:a] + " " * (b - a) + lines[r - 1][b:]
        if tok.type not in (tokenize.COMMENT, tokenize.NL):
            prev = tok.type
    return "\n".join(lines)


def production_sources() -> list[Path]:
    """The C and Python files scanned (no build trees, no venv, no tests)."""
    files: set[Path] = set()
    for d in PY_DIRS:
        files |= set((ROOT / d).rglob("*.py"))
    for d in C_DIRS:
        files |= set((ROOT / d).rglob("*.c")) | set((ROOT / d).rglob("*.h"))
    return sorted(p for p in files if "tests" not in p.relative_to(ROOT).parts and ".venv" not in p.parts)


def test_no_spec_number_is_copied() -> None:
    """The project's C and Python sources hold no hand copy of a wire.json number."""
    found = []
    files = production_sources()
    assert len(files) > 50, "the scan found too few sources to be meaningful"
    for p in files:
        found += scan_file(str(p.relative_to(ROOT)))
    assert not found, "numbers of wire.json copied by hand (use wire_gen.h / host.wire):\n" + "\n".join(found)


def test_exceptions_are_still_needed() -> None:
    """Every listed exception still matches a literal (a stale exception would hide a future copy)."""
    for (path, v), why in EXCEPTIONS.items():
        text = (ROOT / path).read_text()
        lits = c_literals(path, text) if path.endswith((".c", ".h")) else py_literals(path, text)
        assert any(lt.value == v for lt in lits), f"exception {path} {v} ({why}) matches nothing: remove it"


@pytest.mark.parametrize("path, line", [
    ("hil/timing.py", "BUDGET_CYCLES = 480_000"),
    ("hil/timing.py", "COUNTER_SPURIOUS = 5"),
    ("hil/timing.py", 'STATE_NAMES = {0: "QUALIFY", 1: "SHAPE", 2: "DRAIN"}'),
    ("hil/firmware.py", 'COUNTERS = ("overruns", "link_losses", "serial_dropped")'),
    ("hil/scenarios.py", "TICK_S = 0.005"),
    ("hil/e2e_run.py", "TICK_RATE_HZ = 200.0"),
    ("host/table.py", "DEFAULT_MAX_TAPS = 32"),
    ("host/table.py", "DEFAULT_RING_TICKS = 1024"),
    ("hil/design.py", "ok = int(q.gains_q.sum()) != 32768"),
    ("hil/cli.py", '"qualify_s": ticks * 0.005,'),
    ("host/joystick_profiles.py", "def trapezoid(rate_hz: float = 200.0): pass"),
    ("hil/dense_fir.c", "#define DFIR_RING_TICKS 1024"),
    ("host/table.py", "t = max(1, int(round(100_000 / int(sample_period_us))))"),
    ("host/design.py", "def design(spec, link_timeout_ms: float = 100.0): pass"),
    ("host/design.py", "DEFAULT_LINK_TIMEOUT_MS = 100.0"),
    ("host/wire.py", "x = SYNC == 0x7E"),
    ("host/wire.py", "length = data[1]"),
    ("host/wire.py", 'return Frame(cmd=data[2], seq=data[3], payload=data[4:2 + length])'),
    ("host/wire.py", "if len(data) != length + 4: pass"),
    ("host/wire.py", 'ERRS = {"BAD_CRC": 8}'),
    ("firmware/core/include/crane_fw.h", "#define CRANE_MAX_TAPS 32"),
    ("firmware/core/include/crane_fw.h", "enum {\n    FW_COUNTER_OVERRUNS = 0,\n    FW_COUNTER_LINK_LOSSES,\n};"),
    ("firmware/ports/lpc1768/board.h", "#define LPC1768_CCLK_HZ 96000000u"),
    ("firmware/ports/lpc1768/board.h", "#define LPC1768_CYCLES_PER_TICK 480000u"),
    ("firmware/ports/mps2-an385/board.h", "#define MPS2_TICK_US 5000u"),
    ("firmware/core/src/fw_protocol.c", "uint16_t crc = fw_ld16(dev->frame + 2u + flen);"),
    ("firmware/core/src/fw_protocol.c", "execute(dev, dev->frame[2], dev->frame[3], dev->frame + 4u, flen - 2u);"),
    ("firmware/core/src/fw_device.c", "uint32_t total = len + 6u;"),
    ("firmware/core/src/fw_table.c", "#define FW_DEFAULT_LINK_TIMEOUT_US 100000u"),
])
def test_a_reintroduced_copy_is_caught(path: str, line: str) -> None:
    """Each copy this work removed, put back into (a copy of) its file, fails the scan."""
    text = (ROOT / path).read_text() + "\n" + line + "\n"
    before = set(scan_file(path))
    after = set(scan(path, text))
    assert after - before, f"{line!r} in {path} was not caught"


@pytest.mark.parametrize("path, line", [
    ("host/xbee.py", "START = 0x7E"),                                 # XBee's delimiter, not our SYNC
    ("firmware/core/src/fw_protocol.c", "uint32_t flen = dev->frame[WIRE_FRAME_HDR_OFF_LEN];"),
    ("hil/timing.py", "x = 0  # 5000 in a comment is prose"),
    ("hil/timing.py", "n = len(taps) + 1"),                            # not a frame file
    ("host/wire.py", "crc = 0xFFFF"),                                  # CRC algorithm constant, not in the spec
])
def test_legitimate_code_is_not_flagged(path: str, line: str) -> None:
    """The scan is precise: code that only looks like a copy passes."""
    base = (ROOT / path).read_text()
    assert set(scan(path, base + "\n" + line + "\n")) == set(scan_file(path))
