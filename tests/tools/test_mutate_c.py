"""tools/mutate_c.py: the mutant generator, the equivalents file and the kill-rate arithmetic.

The end-to-end path (copies, builds, ctest, pytest per mutant) runs in scripts/test.sh as the
sampled mutation run; here the parts whose mistakes would make its figure wrong.
"""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("mutate_c", ROOT / "tools" / "mutate_c.py")
mc = importlib.util.module_from_spec(_spec)
sys.modules["mutate_c"] = mc
_spec.loader.exec_module(mc)

SRC = """\
#include <string.h>
#define LIMIT 3u
/* a < b in a comment */
static const char *name = "x < y";
static int f(int a, int b)
{
    uint8_t buf[16];
    if (a < LIMIT && !b) {
        a += 2;
    }
    g(a, b);
    return a * b;
}
"""


def descriptions(src: str) -> list[tuple[str, str]]:
    return [(m.operator, m.description) for m in mc.generate("t.c", src)]


def test_tokenizer_skips_comments_strings_and_preprocessor():
    texts = [t.text for t in mc.tokenize(SRC)]
    assert "include" not in texts and "LIMIT" in texts and '"x < y"' not in texts
    assert texts.count("<") == 1  # only the one in f's code


def test_every_operator_and_nothing_else():
    got = descriptions(SRC)
    expected = {
        ("BRANCH", "if (a < LIMIT && !b) -> if (0)"), ("BRANCH", "if (a < LIMIT && !b) -> if (1)"),
        ("NEG", "if (a < LIMIT && !b) -> if (!(a < LIMIT && !b))"),
        ("ROR", "< -> <="), ("ROR", "< -> >="), ("LCR", "&& -> ||"), ("NEG", "!b -> b"),
        ("SDL", "a += 2; -> ;"), ("AOR", "+= -> -="), ("CONST", "2 -> 3"), ("CONST", "2 -> 1"),
        ("SDL", "g(a, b); -> ;"), ("SWAP", "a, b -> b, a"), ("AOR", "* -> /"),
    }
    assert set(got) == expected
    assert len(got) == len(expected)  # no duplicates
    # the array size of a declaration and the pointer star of a declaration are not mutated
    assert ("CONST", "16 -> 17") not in got


def test_mutants_apply_and_are_distinct():
    ms = mc.generate("t.c", SRC)
    outs = {m.apply(SRC) for m in ms}
    assert len(outs) == len(ms) and SRC not in outs
    assert all(m.function == "f" for m in ms)
    assert len({m.ident for m in ms}) == len(ms)


def test_kill_rate_excludes_compile_errors():
    m = mc.generate("t.c", SRC)[0]
    rs = [mc.Result(m, "killed")] * 9 + [mc.Result(m, "survived")] * 2 + [mc.Result(m, "compile-error")] * 5
    assert mc.kill_rate(rs) == pytest.approx(100.0 * 9 / 11)
    text = mc.report(rs, n_total=20, n_equiv=4, sampled=False)
    assert "killed: 9" in text and "survived: 2" in text and "equivalent: 4" in text and "compile-error: 5" in text
    assert "81.8 %" in text and "(20 total - 5 compile errors - 4 equivalents)" in text
    assert mc.kill_rate([mc.Result(m, "compile-error")]) is None


def test_equivalents_file_is_well_formed():
    eqs = mc.load_equivalents(mc.EQUIVALENTS)
    assert eqs, "the equivalents file is empty or missing"
    assert all(len(e.reason) > 20 for e in eqs)
    assert len({(e.file, e.function, e.line, e.mutation, e.nth, e.prev) for e in eqs}) == len(eqs)  # no duplicates
    # (that every entry still matches a mutant is checked by every full run: it exits 2 otherwise)


def test_equivalent_matching():
    m = next(x for x in mc.generate("t.c", SRC) if x.operator == "SDL" and "g(a" in x.description)
    assert mc.Equivalent("t.c", "f", "g(a, b);", "g(a, b); -> ;", "r").matches(m)
    assert mc.Equivalent("t.c", "", "g(a, b);", "g(a, b); -> ;", "r").matches(m)  # any function
    assert not mc.Equivalent("t.c", "h", "g(a, b);", "g(a, b); -> ;", "r").matches(m)
    assert not mc.Equivalent("u.c", "f", "g(a, b);", "g(a, b); -> ;", "r").matches(m)


def test_equivalent_told_apart_by_the_lines_before():
    # the same statement after the same line, twice: only the line before that tells them apart
    src = ("void f(int a) {\n    if (a > 1) {\n        g(a);\n        h();\n    }\n"
           "    if (a < 0) {\n        g(a);\n        h();\n    }\n}\n")
    hs = [x for x in mc.generate("t.c", src) if x.operator == "SDL" and x.description == "h(); -> ;"]
    assert [x.line for x in hs] == [4, 8]
    first = mc.Equivalent("t.c", "f", "h();", "h(); -> ;", "r", prev="g(a);", prev2="if (a > 1) {")
    assert [first.matches(x) for x in hs] == [True, False]
    both = mc.Equivalent("t.c", "f", "h();", "h(); -> ;", "r", prev="g(a);")
    assert [both.matches(x) for x in hs] == [True, True]


def test_equivalents_file_errors(tmp_path):
    p = tmp_path / "eq.toml"
    p.write_text('[[equivalent]]\nfile = "a.c"\nline = "x;"\nmutation = "x; -> ;"\n')
    with pytest.raises(ValueError, match="lacks reason"):
        mc.load_equivalents(p)
    p.write_text("[[equivalent]\n")
    with pytest.raises(ValueError):
        mc.load_equivalents(p)


def test_bad_arguments_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        mc.main(["--jobs", "0"])
    assert exc.value.code == mc.EXIT_USAGE
    assert mc.main(["--only", "nosuch.c:1:ROR:000000", "--list"]) == mc.EXIT_USAGE
    assert "unknown mutant id" in capsys.readouterr().err


def test_a_relative_workdir_is_the_callers(tmp_path, monkeypatch):
    """The worker copies build inside themselves: ``--workdir`` is resolved against the directory
    the tool was started in, once, before any worker uses it (a relative path made cmake look for
    the copy inside the copy)."""
    monkeypatch.chdir(tmp_path)
    a = mc.parse_args(["--workdir", "mut", "--list"])
    assert a.workdir == tmp_path / "mut" and a.workdir.is_absolute()


def _fake_worker(step):
    """A stand-in for mutate_c.Worker: no copies, no builds; ``run`` calls ``step(calls, m)``
    (``calls`` counting from 1) and returns what it returns."""

    class FakeWorker:
        ctest_s = pytest_s = 0.0

        def __init__(self, root, tree):
            self.calls = 0

        def sync(self):
            pass

        def configure(self):
            pass

        def baseline(self):
            pass

        def run(self, m, original):
            self.calls += 1
            return step(self.calls, m)

    return FakeWorker


def test_a_stopped_run_keeps_its_outcomes_for_resume(tmp_path, monkeypatch, capsys):
    """Ctrl-C in a run: the mutants done so far are written to --results (so --resume goes on from
    them) and the exit code is 2. The workers are stand-ins: the first mutant killed, then the
    interrupt (as a real Ctrl-C reaches the main thread while a job runs)."""
    import json

    def step(calls, m):
        if calls == 1:
            return mc.Result(m, "killed", "ctest", "fw_core", 0.1)
        raise KeyboardInterrupt

    monkeypatch.setattr(mc, "Worker", _fake_worker(step))
    out = tmp_path / "r.json"
    rc = mc.main(["--jobs", "1", "--file", "fw_crc.c", "--results", str(out), "--workdir", str(tmp_path / "w")])
    assert rc == 2
    done = json.loads(out.read_text())["results"]
    assert len(done) == 1 and done[0]["status"] == "killed" and done[0]["file"] == "fw_crc.c"
    assert "--resume" in capsys.readouterr().err


@pytest.mark.parametrize("signame", ["SIGTERM", "SIGINT"])
def test_a_signalled_run_stops_the_same_way_and_restores_the_handlers(tmp_path, monkeypatch, capsys, signame):
    """SIGTERM (a script's kill) and SIGINT (also where a background shell ignored it) stop a run
    like Ctrl-C: outcomes kept for --resume, exit 2, and the caller's handlers back afterwards."""
    import json
    import os
    import signal
    import time

    sig = getattr(signal, signame)

    def step(calls, m):
        if calls == 1:
            time.sleep(0.3)        # a mutant takes time: the main thread is waiting on the jobs
        if calls == 2:
            os.kill(os.getpid(), sig)
            time.sleep(0.5)        # the main thread takes the signal meanwhile
        return mc.Result(m, "killed", "ctest", "fw_core", 0.1)

    monkeypatch.setattr(mc, "Worker", _fake_worker(step))
    before = signal.signal(sig, signal.SIG_IGN)
    try:
        out = tmp_path / "r.json"
        rc = mc.main(["--jobs", "1", "--file", "fw_crc.c", "--results", str(out), "--workdir", str(tmp_path / "w")])
        assert rc == 2
        done = json.loads(out.read_text())["results"]
        assert 2 <= len(done) < 10 and all(d["status"] == "killed" for d in done)
        assert "--resume" in capsys.readouterr().err
        assert signal.getsignal(sig) == signal.SIG_IGN
    finally:
        signal.signal(sig, before)
