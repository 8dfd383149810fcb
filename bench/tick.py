"""The tick ISR's cost per state and per tap count, beside CMSIS-DSP's ``arm_fir_sparse_q15``
(issue 16, "The tick near its bound"). Run by hand, not part of CI::

    .venv/bin/python bench/tick.py                 # both images, CMSIS-DSP, issue 15's bound
    .venv/bin/python bench/tick.py --quick         # without issue 15's all-axes run
    .venv/bin/python bench/tick.py --taps 2,4,16 --no-cmsis
    .venv/bin/python bench/tick.py --elf1 A.elf --elf3 B.elf   # images built elsewhere (a before/after)

What it prints, every figure under the same counter (Unicorn as a Cortex-M3, estimated cycles of
:mod:`hil.cm3_cycles`) and code built with the same flags (``-O2 -mcpu=cortex-m3 -mthumb``: the
board build compiles the tick's ``fw_device.c`` at -O2 in its otherwise -Os image):

1. Our tick: the LPC1768 image's ``TIMER0_IRQHandler`` plus 12 + 12 cycles of exception entry
   and exit, as ``hil.timing`` counts it, through the every-state scenario of
   :func:`hil.timing.run_timing_scenario` with a table of 1, 2, 4, 8, 16 and 32 taps (spread
   over 40 ticks, qualify 30, link timeout 20), on the one-axis image
   (``ensure_lpc1768_elf(axes=1)``) and the three-axis one (one axis moving). Per state the worst
   tick, and a least-squares line over the tap counts: cycles per tap and the fixed part (the
   line at 0 taps). The states whose worst tick scatters a change (shape, ramp, drain, link
   loss) have the per-tap slope; idle, qualify, spurious and swap do no tap work.
2. CMSIS-DSP's ``arm_fir_sparse_q15`` at blockSize 1 on the same taps (2 .. 32: its tap loop
   runs ``numTaps - 2`` times, so one tap underflows), compiled from the C sources of the PyPI
   ``cmsisdsp`` sdist with ``bench/cmsis/sparse_tick.c`` (the call wrapper the counter runs) and
   ``bench/cmsis/cmsis_compiler.h`` (the CMSIS-Core intrinsics the sdist lacks). Its cost is
   every tick's (it gathers y(n) = sum g_k x(n - d_k) each tick); ours is paid only on a tick
   whose accepted input changes. Its outputs are checked against numpy's truncated convolution.
3. How far a real board's DWT count of each state's worst tick (one-axis image, 16 taps) could
   be from the estimate: :func:`hil.cm3_cycles.board_deviation` over the tick's traced
   instructions (the TRM's pipelining and P range, the flash accelerator's line fetches), and the
   peripheral reads it cannot bound.
4. Issue 15's bound: the three-axis image with all three axes moving at 16 taps against
   3 x the one-axis worst + 100 (:func:`hil.timing.axes_scaling`).

The targets (issue 16): <= 14 cycles per tap and <= 150 cycles fixed in every state, on the
one-axis image. The sdist is fetched once into ``<cache>/cmsisdsp`` (``crane_shaper.paths.cache_dir``;
``--cache DIR`` for another) with ``pip download cmsisdsp==1.10.3 --no-binary cmsisdsp --no-deps``
(``--no-binary :all:`` would build numpy from source to prepare the metadata); without network or
pip the CMSIS column says why and the rest still runs.
"""
from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

# bench/ holds a hil.py: keep this folder off the import path, the repository root first.
_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != _HERE]
sys.path.insert(0, os.path.dirname(_HERE))

import numpy as np  # noqa: E402

from crane_shaper import paths  # noqa: E402
from host.table import decode_table  # noqa: E402
from hil import cm3_cycles  # noqa: E402
from hil.emu import CortexM3, MemoryMap  # noqa: E402
from hil.timing import (FirmwareMachine, axes_scaling, ensure_lpc1768_elf, resequenced,  # noqa: E402
                        run_timing_scenario, spread_table)

TAPS = (1, 2, 4, 8, 16, 32)
SPAN_TICKS = 40
QUALIFY_TICKS = 30
TIMEOUT_TICKS = 20
TARGET_PER_TAP = 14.0
TARGET_FIXED = 150.0
STATES = ("idle", "qualify", "spurious", "shape", "ramp", "drain", "link_loss", "swap")
SCATTER_STATES = ("shape", "ramp", "drain", "link_loss")
EXC = cm3_cycles.EXCEPTION_ENTRY_CYCLES + cm3_cycles.EXCEPTION_EXIT_CYCLES

CMSIS_VERSION = "1.10.3"
CMSIS_SDIST_SHA256 = "307d32298faa7c58db912851027fce35f886fec7eb1a27c4b309ce1a97f47519"
CMSIS_FILES = ("Source/FilteringFunctions/arm_fir_sparse_q15.c",
               "Source/FilteringFunctions/arm_fir_sparse_init_q15.c")
#: the board build's code generation flags (cmake/arm-none-eabi.cmake, fw_device.c at -O2); hosted, as
#: CMSIS-DSP is built (-ffreestanding would turn its 4-byte memcpy helpers into calls)
CFLAGS = ["-O2", "-mcpu=cortex-m3", "-mthumb", "-mfloat-abi=soft", "-std=c11"]


def bench_table(taps: int) -> bytes:
    """The bench's table of ``taps`` taps (gains as equal as Q15 allows, summing to 1.0)."""
    return spread_table(taps, max(SPAN_TICKS, taps - 1), QUALIFY_TICKS, TIMEOUT_TICKS, 5)


def tick_costs(elf: Path, taps: tuple[int, ...] = TAPS) -> dict[int, dict[str, int]]:
    """{taps: {state: worst estimated cycles of the tick ISR, exception entry and exit included}}."""
    out: dict[int, dict[str, int]] = {}
    for n in taps:
        t = bench_table(n)
        run = run_timing_scenario(FirmwareMachine(elf), t, resequenced(t, 1000), 64)
        out[n] = {k: v["max_cycles"] for k, v in run.per_state().items()}
    return out


def fit(costs: dict[int, int]) -> tuple[float, float, float]:
    """Least-squares line through (taps, cycles) for 2 taps and more: (cycles per tap, fixed cycles,
    worst residual). One tap is left out: a table of one tap at delay 0 has no drain, so its
    release tick (a scatter) is labelled idle."""
    costs = {k: v for k, v in costs.items() if k >= 2} or costs
    n = np.array(sorted(costs), dtype=float)
    c = np.array([costs[k] for k in sorted(costs)], dtype=float)
    if n.size < 2:
        return 0.0, float(c[0]), 0.0
    slope, icpt = np.polyfit(n, c, 1)
    return float(slope), float(icpt), float(np.max(np.abs(c - (slope * n + icpt))))


def board_bounds(elf: Path, taps: int = 16) -> dict[str, object]:
    """Per state, the hil.cm3_cycles.Deviation of its worst tick (``taps`` taps): how far a board's DWT
    count of that tick could be from the estimate (the scenario of tick_costs, every tick traced)."""
    m = FirmwareMachine(elf)
    devs: list = []

    def traced():
        res, dev = m.tick_traced()
        devs.append(dev)
        return res

    m.tick = traced
    t = bench_table(taps)
    run = run_timing_scenario(m, t, resequenced(t, 1000), 64)
    out: dict[str, object] = {}
    for k, rec in enumerate(run.ticks):
        cur = out.get(rec.label)
        if cur is None or devs[k].model > cur.model:
            out[rec.label] = devs[k]
    return out


# --- CMSIS-DSP -----------------------------------------------------------------------------------

def cmsis_sources(cache: Path) -> tuple[Path | None, str]:
    """The extracted CMSIS-DSP sources (Include, PrivateInclude, the two sparse-FIR files) under
    ``cache``, fetched from PyPI on first use; (None, why) when that is not possible."""
    root = cache / f"cmsisdsp-{CMSIS_VERSION}"
    if all((root / f).is_file() for f in CMSIS_FILES) and (root / "Include" / "arm_math.h").is_file():
        return root, f"cached in {root}"
    cache.mkdir(parents=True, exist_ok=True)
    sdist = cache / f"cmsisdsp-{CMSIS_VERSION}.tar.gz"
    if not sdist.is_file():
        print(f"CMSIS-DSP: downloading the cmsisdsp {CMSIS_VERSION} sdist into {cache} (pip download) ...",
              flush=True)
        cmd = [sys.executable, "-m", "pip", "download", f"cmsisdsp=={CMSIS_VERSION}", "--no-binary", "cmsisdsp",
               "--no-deps", "--quiet", "-d", str(cache)]
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        except (OSError, subprocess.TimeoutExpired) as exc:
            return None, f"pip download failed: {exc}"
        if proc.returncode != 0 or not sdist.is_file():
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
            return None, f"pip download cmsisdsp=={CMSIS_VERSION} failed (network?): {tail[0]}"
    digest = hashlib.sha256(sdist.read_bytes()).hexdigest()
    if digest != CMSIS_SDIST_SHA256:
        return None, f"{sdist} has sha256 {digest}, not the measured sdist's {CMSIS_SDIST_SHA256}"
    prefix = f"cmsisdsp-{CMSIS_VERSION}/"
    with tarfile.open(sdist) as tar:
        members = [m for m in tar.getmembers() if m.isfile() and m.name.startswith(prefix)
                   and (m.name[len(prefix):] in CMSIS_FILES
                        or m.name[len(prefix):].startswith(("Include/", "PrivateInclude/")))]
        if len(members) < 3:
            return None, f"{sdist} lacks the CMSIS-DSP C sources ({', '.join(CMSIS_FILES)})"
        tar.extractall(cache, members=members)
    if not all((root / f).is_file() for f in CMSIS_FILES):
        return None, f"{sdist} lacks {CMSIS_FILES}"
    return root, f"extracted from {sdist.name} into {root}"


def build_cmsis(src: Path, workdir: Path) -> Path:
    """Compile arm_fir_sparse_q15 (+ its init and bench/cmsis/sparse_tick.c) into an ELF."""
    gcc = shutil.which("arm-none-eabi-gcc")
    if gcc is None:
        raise RuntimeError("arm-none-eabi-gcc not found (apt-get install gcc-arm-none-eabi)")
    ld = workdir / "cs.ld"
    ld.write_text("SECTIONS { . = 0x0; .text : { *(.text*) *(.rodata*) }\n"
                  " . = 0x20000000; .data : { *(.data*) } .bss : { *(.bss*) *(COMMON) } }\n")
    out = workdir / "cmsis_sparse.elf"
    here = Path(_HERE) / "cmsis"
    cmd = [gcc, *CFLAGS, "-nostdlib", "-DARM_MATH_LOOPUNROLL", f"-I{here}", f"-I{src / 'Include'}",
           f"-I{src / 'PrivateInclude'}", "-e", "cs_tick", "-T", str(ld), str(here / "sparse_tick.c"),
           *(str(src / f) for f in CMSIS_FILES), "-o", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"compiling CMSIS-DSP's sparse FIR failed:\n{proc.stderr}")
    return out


def cmsis_costs(elf: Path, taps: tuple[int, ...]) -> dict[int, int]:
    """{taps: worst estimated cycles of one cs_tick call (blockSize 1) over a steady run}; every
    output checked against numpy's truncated convolution of the same input."""
    out: dict[int, int] = {}
    for n in taps:
        if n < 2:
            continue
        info = decode_table(bench_table(n))       # the very taps of our tick's run
        delays = [int(d) for d in info["delays_ticks"]]
        gains = [int(g) for g in info["gains_q15"]]    # <= 1/2 for 2 taps and more: Q15 fits
        cpu = CortexM3(elf, MemoryMap.generic())
        cpu.write(cpu.symbol("cs_coeffs"), np.array(gains, dtype=np.int16).tobytes())
        cpu.write(cpu.symbol("cs_delays"), np.array(delays, dtype=np.int32).tobytes())
        cpu.write(cpu.symbol("cs_num_taps"), int(n).to_bytes(4, "little"))
        cpu.write(cpu.symbol("cs_max_delay"), int(delays[-1]).to_bytes(4, "little"))
        cpu.call("cs_init")
        rng = np.random.default_rng(n)
        x = rng.integers(-32767, 32768, size=3 * (delays[-1] + 1) + 20)
        worst = 0
        for i, v in enumerate(x):
            r = cpu.call("cs_tick", int(v) & 0xFFFFFFFF)
            y = (r.value & 0xFFFF) - (0x10000 if r.value & 0x8000 else 0)
            acc = sum(g * int(x[i - d]) for g, d in zip(gains, delays) if i - d >= 0)
            want = max(-(1 << 15), min((1 << 15) - 1, acc >> 15))   # CMSIS: truncate, __SSAT(., 16)
            if y != want:
                raise RuntimeError(f"arm_fir_sparse_q15 ({n} taps) tick {i}: {y}, numpy {want}")
            if i > delays[-1]:
                worst = max(worst, r.cycles)
        out[n] = worst
    return out


# --- report --------------------------------------------------------------------------------------

def _row(label: str, cols: list[str], tail: str) -> str:
    return f"  {label:10s}" + "".join(f"{c:>6s}" for c in cols) + tail


def print_image(title: str, costs: dict[int, dict[str, int]]) -> dict[str, tuple[float, float, float]]:
    taps = sorted(costs)
    print(f"\n{title}: worst tick per state, estimated cycles (exception entry + exit {EXC} included)")
    print(_row("taps", [str(n) for n in taps], f"  {'/tap':>6s} {'fixed':>6s} {'fit err':>7s}"))
    fits = {}
    for st in STATES:
        pts = {n: costs[n][st] for n in taps if st in costs[n]}
        if not pts:
            continue
        f = fit(pts)
        fits[st] = f
        print(_row(st, [str(pts.get(n, "-")) for n in taps], f"  {f[0]:6.2f} {f[1]:6.1f} {f[2]:7.1f}"))
    return fits


def verdict(name: str, fits: dict[str, tuple[float, float, float]]) -> str:
    per_tap = max(fits[s][0] for s in SCATTER_STATES if s in fits)
    worst_state = max(fits, key=lambda s: fits[s][1])
    fixed = fits[worst_state][1]
    ok_t = "met" if per_tap <= TARGET_PER_TAP else "MISSED"
    ok_f = "met" if fixed <= TARGET_FIXED else "MISSED"
    return (f"{name}: {per_tap:.2f} cycles per tap (target <= {TARGET_PER_TAP:g}: {ok_t}); fixed part "
            f"{fixed:.0f} cycles at worst ({worst_state}; {fixed - EXC:.0f} without the exception entry and "
            f"exit; target <= {TARGET_FIXED:g}: {ok_f})")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--taps", default=",".join(map(str, TAPS)), help="tap counts (default %(default)s)")
    ap.add_argument("--elf1", type=Path, help="the one-axis image (default: ensure_lpc1768_elf(axes=1))")
    ap.add_argument("--elf3", type=Path, help="the three-axis image (default: ensure_lpc1768_elf())")
    ap.add_argument("--no-cmsis", action="store_true", help="skip CMSIS-DSP")
    ap.add_argument("--quick", action="store_true", help="skip issue 15's all-axes-moving bound")
    ap.add_argument("--cache", type=Path, default=None, help="where the cmsisdsp sdist is kept")
    a = ap.parse_args(argv)
    taps = tuple(sorted({int(t) for t in a.taps.split(",")}))
    elf1 = a.elf1 or ensure_lpc1768_elf(axes=1)
    elf3 = a.elf3 or ensure_lpc1768_elf()
    print(f"counter: Unicorn Cortex-M3, hil/cm3_cycles.py (P = {cm3_cycles.PIPELINE_REFILL}); code -O2 "
          f"-mcpu=cortex-m3 -mthumb; table: taps spread over {SPAN_TICKS} ticks, qualify {QUALIFY_TICKS}")
    print(f"one-axis image {elf1}\nthree-axis image {elf3}")
    fits1 = print_image("one-axis image", tick_costs(elf1, taps))
    fits3 = print_image("three-axis image, one axis moving", tick_costs(elf3, taps))
    cm = None
    if not a.no_cmsis:
        src, why = cmsis_sources(a.cache or paths.cache_dir() / "cmsisdsp")
        if src is None:
            print(f"\nCMSIS-DSP arm_fir_sparse_q15: not measured: {why}")
        else:
            with tempfile.TemporaryDirectory(prefix="bench_cmsis_") as tmp:
                try:
                    cm = cmsis_costs(build_cmsis(src, Path(tmp)), taps)
                except RuntimeError as exc:
                    print(f"\nCMSIS-DSP arm_fir_sparse_q15: not measured: {exc}")
            if cm:
                ct = sorted(cm)
                f = fit(cm)
                print(f"\nCMSIS-DSP {CMSIS_VERSION} arm_fir_sparse_q15, blockSize 1, every tick (sources {why}; "
                      f"the cs_tick wrapper's call included, no exception entry/exit), outputs == numpy:")
                print(_row("taps", [str(n) for n in ct], f"  {'/tap':>6s} {'fixed':>6s} {'fit err':>7s}"))
                print(_row("any tick", [str(cm[n]) for n in ct], f"  {f[0]:6.2f} {f[1]:6.1f} {f[2]:7.1f}"))
    print()
    print(verdict("one-axis image (the target's)", fits1))
    print(verdict("three-axis image, one axis moving", fits3))
    if cm:
        f = fit(cm)
        ours = max(fits1[s][0] for s in SCATTER_STATES if s in fits1)
        print(f"CMSIS-DSP arm_fir_sparse_q15: {f[0]:.2f} cycles per tap, every tick ({f[0] / ours:.1f}x ours, "
              f"which only a tick with a change of the accepted input pays)")
    bb = board_bounds(elf1, 16)
    print(f"\none-axis image, 16 taps: how far a board's DWT count of the worst tick could be from the estimate "
          f"(hil.cm3_cycles.board_deviation; docs/hil.md \"Timing\"):")
    print(f"  {'state':10s} {'model':>6s} {'low':>6s} {'high':>6s} {'of it flash':>11s} {'APB reads':>9s}")
    for st in STATES:
        if st in bb:
            d = bb[st]
            print(f"  {st:10s} {d.model:6d} {d.low:6d} {d.high:6d} {d.above_flash:11d} {d.peripheral_reads:9d}")
    if not a.quick:
        s = axes_scaling(elf3, elf1, taps=16)
        print(f"issue 15, 16 taps, qualify 240: three axes all moving {s['all_axes_worst_cycles']} cycles, "
              f"bound 3 x {s['one_axis_worst_cycles']} + 100 = {s['bound_cycles']}: "
              f"{'met' if s['within_bound'] else 'MISSED'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
