"""tools/mutation: the Python mutation config and its equivalents list stay true to the code."""
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools" / "mutation"))

import mutate_python as mp  # noqa: E402


@pytest.fixture(scope="module")
def cfg():
    return mp.load_config()


@pytest.fixture(scope="module")
def mutants(cfg):
    return mp.enumerate_mutants(cfg, cfg["module"])


def test_every_listed_equivalent_matches_a_mutant_and_says_why(mutants):
    keys = {m.key for m in mutants}
    for e in mp.load_equivalents():
        assert mp.equivalent_key(e) in keys, f"stale equivalent: {e}"
        assert len(e["reason"]) > 15, f"no real reason given: {e}"


def test_mutant_keys_are_unique_and_sites_are_real(mutants):
    assert len({m.key for m in mutants}) == len(mutants)
    for m in mutants[::97]:
        line = (ROOT / m.module).read_text(encoding="utf-8").splitlines()[m.line_no - 1]
        assert line.strip() == m.line


def test_no_mutant_in_annotations_and_off_by_one_only_on_integers(cfg, tmp_path):
    # `x: int | None` is never evaluated (from __future__ import annotations): no bug to find
    # there; 0.05 -> 1.05 is no realistic bug, 3 -> 2 or 4 is
    src = tmp_path / "m.py"
    src.write_text("from __future__ import annotations\n"
                   "def f(a: int | None, *, b: float = 0.5) -> list[int] | None:\n"
                   "    x: int | None = None\n"
                   "    y = a | 3\n"
                   "    return [x, y, b * 0.05]\n", encoding="utf-8")
    found = mp.enumerate_mutants(cfg, [{"path": str(src), "package": "t"}])
    ops = sorted((m.line_no, m.operator.split("/")[-1]) for m in found)
    assert (4, "ReplaceBinaryOperator_BitOr_BitAnd") in ops  # a | 3: real code
    assert (2, "ReplaceBinaryOperator_BitOr_BitAnd") not in ops  # annotations only
    assert sum(op == "ReplaceBinaryOperator_BitOr_BitAnd" for _, op in ops) == 1
    assert [n for n, op in ops if op == "NumberReplacer"] == [4, 4]  # 3 +- 1; not 0.5 nor 0.05
    assert [n for n, op in ops if op == "ReplaceBinaryOperator_Mul_Div"] == [5]  # b * 0.05, not *,


def test_a_failing_baseline_names_its_test(tmp_path, monkeypatch, capsys):
    """The coverage run before a full run: when the unmutated tests fail, the tool exits with
    EXIT_BASELINE and names the failing test (pytest's report is kept in a log)."""
    tree = tmp_path / "tree"
    (tree / "pkg").mkdir(parents=True)
    (tree / "pkg" / "__init__.py").write_text("")
    (tree / "pkg" / "mod.py").write_text("def f(x):\n    return x + 1\n")
    (tree / "test_mod.py").write_text(
        "from pkg.mod import f\n\ndef test_ok():\n    assert f(1) == 2\n\n"
        "def test_broken():\n    assert f(1) == 3\n")
    monkeypatch.setattr(mp, "OUT_DIR", tmp_path / "out")
    mod = {"path": "pkg/mod.py", "package": "pkg", "tests": ["test_mod.py"]}
    with pytest.raises(SystemExit) as exc:
        mp.coverage_selection(tree, [mod], {"pkg": ["test_mod.py"]})
    assert exc.value.code == mp.EXIT_BASELINE
    err = capsys.readouterr().err
    assert "baseline" in err and "test_mod.py::test_broken" in err and "test_ok" not in err
    assert "1 failed, 1 passed" in (tmp_path / "out" / "coverage-run.log").read_text()
