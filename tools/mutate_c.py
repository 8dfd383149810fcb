#!/usr/bin/env python3
"""Mutation testing of the C firmware core (``firmware/core/src``).

Each mutant is one realistic single-token bug applied alone to one source file: a relational
operator moved across its boundary or negated, an arithmetic/bitwise/logical operator swapped,
an integer constant off by one, an expression statement removed, an ``if`` branch forced taken
or not taken or its condition negated, a ``!`` dropped, or two adjacent call arguments swapped.
Identical mutated sources are generated once. For each mutant the tool rebuilds the native
library, the native executable and the cmocka tests in a copy of the tree (its own build
directory, never ``build-native`` of the checkout and never the checkout's sources), then runs,
kill-fast, ctest (stopping at the first failure) and then ``pytest -x tests/firmware`` (without
the Frama-C broken-copy test, ``PYTEST_IGNORE``) against the mutated library. A mutant is *killed* when a test fails or a step exceeds its timeout (an
infinite loop), *survives* when everything passes, and is a *compile error* when the build fails
(``-Werror`` included): those are not counted as kills.

Mutants listed in the equivalents file (``tools/mutate_c_equivalents.toml``: file, the source
line's text, the mutation, the reason) are excluded, so the figure is honest::

    kill rate = killed / (total - compile errors - listed equivalents)

Usage (from the repository root, with the project's venv on PATH)::

    python tools/mutate_c.py                     # full run, 2 parallel jobs
    python tools/mutate_c.py --sample 40 --seed 11 --min-kill-rate 90   # CI sample
    python tools/mutate_c.py --list              # print the mutants, run nothing

Exit codes: 0 the kill rate is at least ``--min-kill-rate``; 1 it is below; 2 bad arguments,
an unreadable equivalents file (or, on a full run, a stale entry: one that matches no mutant), or
a tree whose unmutated build or tests fail.
See docs/testing.md.
"""
from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import tomllib
from collections.abc import Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from concurrent.futures import wait as futures_wait
from pathlib import Path

EXIT_OK = 0
EXIT_BELOW_TARGET = 1
EXIT_USAGE = 2

ROOT = Path(__file__).resolve().parent.parent
SRC_REL = Path("firmware/core/src")
EQUIVALENTS = ROOT / "tools" / "mutate_c_equivalents.toml"
PYTEST_PATHS = ("tests/firmware",)
#: Not run against a mutant: the broken-copy proofs (Frama-C's WP, minutes per run) check the
#: proofs, not the code's behaviour, and scripts/prove.sh proves the real tree in CI. Leaving them
#: out can only lower the kill rate (a mutant they would kill counts as a survivor).
PYTEST_IGNORE = ("tests/firmware/test_proofs.py",)

# ---------------------------------------------------------------- lexing

_TOKEN_RE = re.compile(
    r"""
    (?P<comment>/\*.*?\*/|//[^\n]*)
  | (?P<pp>^[ \t]*\#(?:[^\n\\]|\\.)*)
  | (?P<string>"(?:[^"\\\n]|\\.)*"|'(?:[^'\\\n]|\\.)*')
  | (?P<number>(?:0[xX][0-9a-fA-F]+|[0-9]+)[uUlL]*\b)
  | (?P<ident>[A-Za-z_][A-Za-z0-9_]*)
  | (?P<op><<=|>>=|->|\+\+|--|<<|>>|<=|>=|==|!=|&&|\|\||\+=|-=|\*=|/=|%=|&=|\|=|\^=|[-+*/%<>=!&|^~?:;,.()\[\]{}])
  | (?P<space>\s+)
    """,
    re.VERBOSE | re.DOTALL | re.MULTILINE,
)


@dataclasses.dataclass(frozen=True)
class Token:
    """One C token: its kind (``number``, ``ident``, ``op``), text and offsets in the file."""

    kind: str
    text: str
    start: int
    end: int


def tokenize(text: str) -> list[Token]:
    """Tokens of a C source, without comments, string/char literals, preprocessor lines, spaces.

    Parameters
    ----------
    text : str
        The whole C source file.

    Returns
    -------
    list of Token
        The code tokens in order (string literals are dropped: they are never mutated).

    Examples
    --------
    >>> [t.text for t in tokenize("a = b<=3u; /* c < d */")]
    ['a', '=', 'b', '<=', '3u', ';']
    """
    out: list[Token] = []
    pos = 0
    while pos < len(text):
        m = _TOKEN_RE.match(text, pos)
        if m is None:
            raise ValueError(f"cannot tokenize at offset {pos}: {text[pos:pos + 20]!r}")
        kind = m.lastgroup or ""
        if kind in ("number", "ident", "op"):
            out.append(Token(kind, m.group(), m.start(), m.end()))
        pos = m.end()
    return out


# ---------------------------------------------------------------- mutants


@dataclasses.dataclass(frozen=True)
class Mutant:
    """One mutation of one file: where, which operator, the replaced text and the new text."""

    file: str          # file name under firmware/core/src
    line: int          # 1-based line of the first changed character
    operator: str      # ROR, AOR, LCR, CONST, SDL, BRANCH, NEG, SWAP
    original: str      # replaced source text
    replacement: str   # new source text
    start: int         # offsets of the replaced text in the original file
    end: int
    line_text: str     # the original line, stripped (what the equivalents file names)
    description: str   # "old -> new" on one line (what the equivalents file's `mutation` names)
    function: str = ""  # the enclosing function ("" at file scope)
    nth: int = 1       # 1 for the first mutant with this description on its line, 2 for the next...
    prev_line: str = ""  # the previous non-blank source line, stripped (tells identical lines apart)
    prev2_line: str = ""  # the one before it (where the previous line is the same too)

    @property
    def ident(self) -> str:
        """A short stable id: file, line, operator and a hash of the change."""
        h = hashlib.sha1(f"{self.file}:{self.start}:{self.original}:{self.replacement}".encode()).hexdigest()[:6]
        return f"{self.file}:{self.line}:{self.operator}:{h}"

    def apply(self, text: str) -> str:
        """The mutated source."""
        return text[:self.start] + self.replacement + text[self.end:]


def _one_line(s: str) -> str:
    return re.sub(r"\s+", " ", s).strip()


_ROR = {"<": ("<=", ">="), "<=": ("<", ">"), ">": (">=", "<="), ">=": (">", "<"), "==": ("!=",), "!=": ("==",)}
_AOR = {"+": ("-",), "-": ("+",), "*": ("/",), "/": ("*",), "%": ("/",), "<<": (">>",), ">>": ("<<",),
        "&": ("|",), "|": ("&",), "^": ("|",), "+=": ("-=",), "-=": ("+=",), "++": ("--",), "--": ("++",),
        "|=": ("&=",), "&=": ("|=",), "^=": ("|=",), "<<=": (">>=",), ">>=": ("<<=",)}
_LCR = {"&&": ("||",), "||": ("&&",)}
_KEYWORDS = {"if", "while", "for", "switch", "return", "sizeof", "case", "do", "else", "default"}
_DECL_START = re.compile(r"^(?:const\s+|static\s+|volatile\s+|unsigned\b|signed\b|struct\b|enum\b|void\b|char\b|"
                         r"int\b|short\b|long\b|size_t\b|u?int\d+_t\b|fw_\w+_t\b)")
_VALUE_END = {"number", "ident"}


def _is_binary(tokens: Sequence[Token], i: int) -> bool:
    """Whether the operator at i is binary (its left neighbour ends an operand)."""
    if i == 0:
        return False
    prev = tokens[i - 1]
    if prev.kind == "ident":
        return prev.text not in _KEYWORDS
    return prev.kind in _VALUE_END or prev.text in (")", "]")


_TYPE_NAME = re.compile(r"^(?:u?int\d+_t|size_t|char|int|void|unsigned|short|long|const|volatile|fw_\w+_t)$")


def _is_pointer_decl(tokens: Sequence[Token], i: int) -> bool:
    """Whether the ``*`` at i declares a pointer (``fw_xbee_t *xb``, ``const uint8_t *p``)."""
    return tokens[i].text == "*" and i > 0 and bool(_TYPE_NAME.match(tokens[i - 1].text))


def _functions(tokens: Sequence[Token]) -> list[tuple[int, int, str]]:
    """(start, end, name) of each function body at file scope (a ``{`` after ``name(...)``)."""
    out = []
    depth = 0
    for i, t in enumerate(tokens):
        if t.text == "{":
            if depth == 0 and i > 0 and tokens[i - 1].text == ")":
                j = i - 1
                level = 0
                while j >= 0:
                    if tokens[j].text == ")":
                        level += 1
                    elif tokens[j].text == "(":
                        level -= 1
                        if level == 0:
                            break
                    j -= 1
                name = tokens[j - 1].text if j > 0 and tokens[j - 1].kind == "ident" else ""
                out.append((t.start, tokens[_match_paren(tokens, i)].end, name))
            depth += 1
        elif t.text == "}":
            depth -= 1
    return out


def _match_paren(tokens: Sequence[Token], i: int) -> int:
    """Index of the token closing the bracket opened at tokens[i]."""
    pairs = {"(": ")", "[": "]", "{": "}"}
    opener, closer = tokens[i].text, pairs[tokens[i].text]
    depth = 0
    for j in range(i, len(tokens)):
        if tokens[j].text == opener:
            depth += 1
        elif tokens[j].text == closer:
            depth -= 1
            if depth == 0:
                return j
    raise ValueError(f"unbalanced {opener!r} at offset {tokens[i].start}")


def _in_function_body(tokens: Sequence[Token]) -> list[bool]:
    """For each token, whether it is inside a brace block (code, not a file-scope declaration)."""
    depth = 0
    out = []
    for t in tokens:
        if t.text == "{":
            depth += 1
        out.append(depth > 0 and t.text != "{")
        if t.text == "}":
            depth -= 1
    return out


def generate(file: str, text: str) -> list[Mutant]:
    r"""Every mutant of one C file (deduplicated by the mutated source).

    Parameters
    ----------
    file : str
        Name of the file (recorded in the mutants).
    text : str
        Its source.

    Returns
    -------
    list of Mutant
        In source order.

    Examples
    --------
    >>> src = "int f(int a)\n{\n    if (a < 2) {\n        a++;\n    }\n    return a;\n}\n"
    >>> [m.description for m in generate("x.c", src)]  # doctest: +NORMALIZE_WHITESPACE
    ['if (a < 2) -> if (0)', 'if (a < 2) -> if (1)', '< -> <=', '< -> >=', '2 -> 3', '2 -> 1',
     'a++; -> ;', '++ -> --']
    """
    tokens = tokenize(text)
    body = _in_function_body(tokens)
    funcs = _functions(tokens)

    def function_at(off: int) -> str:
        return next((name for a, b, name in funcs if a <= off < b), "")

    line_starts = [0] + [m.end() for m in re.finditer(r"\n", text)]

    def line_of(off: int) -> int:
        lo, hi = 0, len(line_starts) - 1
        while lo < hi:
            mid = (lo + hi + 1) // 2
            if line_starts[mid] <= off:
                lo = mid
            else:
                hi = mid - 1
        return lo + 1

    lines = text.splitlines()
    raw: list[tuple[str, int, int, str]] = []

    for i, t in enumerate(tokens):
        if not body[i]:
            continue
        if t.kind == "op":
            if t.text in _ROR:
                raw += [("ROR", t.start, t.end, r) for r in _ROR[t.text]]
            elif t.text in _LCR:
                raw += [("LCR", t.start, t.end, r) for r in _LCR[t.text]]
            elif t.text in ("++", "--"):
                raw += [("AOR", t.start, t.end, r) for r in _AOR[t.text]]
            elif t.text in _AOR and (t.text.endswith("=") or _is_binary(tokens, i)) and not _is_pointer_decl(tokens, i):
                raw += [("AOR", t.start, t.end, r) for r in _AOR[t.text]]
            elif t.text == "!":
                raw.append(("NEG", t.start, t.end, ""))
        elif t.kind == "number":
            m = re.fullmatch(r"(0[xX][0-9a-fA-F]+|[0-9]+)([uUlL]*)", t.text)
            assert m is not None
            digits, suffix = m.groups()
            value = int(digits, 0)
            is_hex = digits[:2].lower() == "0x"
            prev = tokens[i - 1].text if i else ""
            if prev == "[" and i + 1 < len(tokens) and tokens[i + 1].text == "]" and _is_decl_line(lines, line_of(t.start)):
                continue  # an array size in a declaration: not behaviour
            for v in (value + 1, value - 1):
                if v < 0:
                    continue
                new = (f"0x{v:0{len(digits) - 2}X}" if is_hex else str(v)) + suffix
                raw.append(("CONST", t.start, t.end, new))
        elif t.kind == "ident" and t.text == "if" and i + 1 < len(tokens) and tokens[i + 1].text == "(":
            close = _match_paren(tokens, i + 1)
            a, b = tokens[i + 1].end, tokens[close].start
            cond = text[a:b]
            raw.append(("BRANCH", a, b, "0"))
            raw.append(("BRANCH", a, b, "1"))
            inner = tokens[i + 2:close]
            n_rel = sum(1 for x in inner if x.text in _ROR)
            has_logic = any(x.text in _LCR for x in inner)
            if has_logic or n_rel == 0:
                raw.append(("NEG", a, b, f"!({cond})"))
        elif (t.kind == "ident" and t.text not in _KEYWORDS and i + 1 < len(tokens) and tokens[i + 1].text == "("
              and (i == 0 or tokens[i - 1].kind != "ident")):
            close = _match_paren(tokens, i + 1)
            args = _split_args(tokens, i + 1, close)
            for k in range(len(args) - 1):
                (a0, a1), (b0, b1) = args[k], args[k + 1]
                first, second = text[a0:a1], text[b0:b1]
                if first.strip() != second.strip():
                    raw.append(("SWAP", a0, b1, f"{second}{text[a1:b0]}{first}"))

    # Statement deletion: one whole expression statement on one line.
    for no, line in enumerate(lines, start=1):
        s = line.strip()
        if not s.endswith(";") or s in (";", "break;") or s.startswith(("return ", "case ", "default", "}", "for ", "#")):
            continue
        if _DECL_START.match(s) or s.count("(") != s.count(")"):
            continue
        prev = next((lines[k].strip() for k in range(no - 2, -1, -1) if lines[k].strip()), "")
        if not prev.endswith((";", "{", "}", ":")) or prev.startswith(("/*", "*", "//")) and not prev.endswith("*/"):
            continue
        off = line_starts[no - 1] + line.index(s)
        if not any(body[k] for k, t in enumerate(tokens) if t.start == off):
            continue
        code_end = off + len(s)
        raw.append(("SDL", off, code_end, ";"))

    mutants: list[Mutant] = []
    seen: set[str] = set()
    for op, a, b, new in sorted(raw, key=lambda r: (r[1], r[0] != "BRANCH", r[0] != "SDL")):
        mutated = text[:a] + new + text[b:]
        digest = hashlib.sha1(mutated.encode()).hexdigest()
        if digest in seen or mutated == text:
            continue
        seen.add(digest)
        ln = line_of(a)
        original = text[a:b]
        label = f"{_one_line(original)} -> {_one_line(new)}"
        if op == "BRANCH" or (op == "NEG" and new.startswith("!(")):
            label = f"if ({_one_line(original)}) -> if ({_one_line(new)})"
        elif op == "NEG":
            label = f"{_one_line(text[a:tokens_after(tokens, a)])} -> {_one_line(text[b:tokens_after(tokens, a)])}"
        before = [lines[k].strip() for k in range(ln - 2, -1, -1) if lines[k].strip()][:2]
        mutants.append(Mutant(file, ln, op, original, new, a, b, lines[ln - 1].strip(), label, function_at(a),
                              prev_line=before[0] if before else "",
                              prev2_line=before[1] if len(before) > 1 else ""))
    count: dict[tuple[int, str], int] = {}
    for k, m in enumerate(mutants):
        key = (m.line, m.description)
        count[key] = count.get(key, 0) + 1
        mutants[k] = dataclasses.replace(m, nth=count[key])
    return mutants


def tokens_after(tokens: Sequence[Token], off: int) -> int:
    """End offset of the token that follows the one starting at ``off`` (for ``!x`` labels)."""
    for k, t in enumerate(tokens):
        if t.start == off:
            return tokens[k + 1].end if k + 1 < len(tokens) else t.end
    return off


def _is_decl_line(lines: Sequence[str], no: int) -> bool:
    return bool(_DECL_START.match(lines[no - 1].strip()))


def _split_args(tokens: Sequence[Token], open_i: int, close_i: int) -> list[tuple[int, int]]:
    """Offsets (start, end) of each top-level argument between tokens[open_i] and tokens[close_i]."""
    out: list[tuple[int, int]] = []
    depth = 0
    first = open_i + 1
    for j in range(open_i + 1, close_i + 1):
        tx = tokens[j].text
        if tx in ("(", "[", "{"):
            depth += 1
        elif tx in (")", "]", "}") and j != close_i:
            depth -= 1
        if (tx == "," and depth == 0) or j == close_i:
            if j > first:
                out.append((tokens[first].start, tokens[j - 1].end))
            first = j + 1
    return out


def all_mutants(root: Path = ROOT) -> list[Mutant]:
    """Every mutant of every ``*.c`` file of ``firmware/core/src`` under ``root``, by file then offset."""
    out: list[Mutant] = []
    for path in sorted((root / SRC_REL).glob("*.c")):
        out += generate(path.name, path.read_text(encoding="utf-8"))
    return out


# ---------------------------------------------------------------- equivalents


@dataclasses.dataclass(frozen=True)
class Equivalent:
    """An entry of the equivalents file: a mutant that no test can kill, and why."""

    file: str
    function: str
    line: str
    mutation: str
    reason: str
    nth: int = 0  # which of several identical mutations on the line (1-based); 0: every one
    prev: str = ""  # the previous non-blank line's text, where the same line appears twice; "": any
    prev2: str = ""  # the non-blank line before that, where the previous one is the same too; "": any

    def matches(self, m: Mutant) -> bool:
        """Whether mutant ``m`` is this entry (same file, source line text and mutation, and the same
        enclosing function when the entry names one)."""
        return (m.file == self.file and (not self.function or m.function == self.function)
                and m.line_text == self.line and m.description == self.mutation
                and (not self.nth or m.nth == self.nth) and (not self.prev or m.prev_line == self.prev)
                and (not self.prev2 or m.prev2_line == self.prev2))


def load_equivalents(path: Path) -> list[Equivalent]:
    """Read the equivalents file (TOML, ``[[equivalent]]`` tables: file, function, line, mutation, reason).

    Raises
    ------
    ValueError
        When the file is malformed or an entry lacks a field or a reason.
    """
    if not path.is_file():
        return []
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: {exc}") from None
    out = []
    for k, e in enumerate(data.get("equivalent", [])):
        missing = [f for f in ("file", "line", "mutation", "reason") if not str(e.get(f, "")).strip()]
        if missing:
            raise ValueError(f"{path}: entry {k + 1} lacks {', '.join(missing)}")
        nth = e.get("nth", 0)
        if not isinstance(nth, int) or nth < 0:
            raise ValueError(f"{path}: entry {k + 1}: nth must be a positive integer")
        out.append(Equivalent(e["file"], str(e.get("function", "")).strip(), e["line"].strip(), e["mutation"].strip(),
                              e["reason"].strip(), nth, str(e.get("prev", "")).strip(),
                              str(e.get("prev2", "")).strip()))
    return out


# ---------------------------------------------------------------- running


@dataclasses.dataclass
class Result:
    """The outcome of one mutant: killed, survived, compile-error (and by which step, how long)."""

    mutant: Mutant
    status: str        # "killed", "survived", "compile-error"
    step: str = ""     # the step that killed it: "ctest", "pytest", "timeout:<step>"
    detail: str = ""   # the first failing test, when known
    seconds: float = 0.0


def _run(cmd: Sequence[str], cwd: Path, timeout_s: float, env: dict[str, str] | None = None) -> tuple[int | None, str]:
    """Run cmd in its own process group; (returncode, output), returncode None on timeout (group killed)."""
    proc = subprocess.Popen(list(cmd), cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=timeout_s)
        return proc.returncode, out
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, _ = proc.communicate()
        return None, out or ""


def _tree_files(root: Path) -> list[str]:
    """Files the worker copies need: what git tracks plus untracked, not ignored files."""
    r = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"], cwd=root,
                       capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"git ls-files failed in {root}: {r.stderr.strip()}")
    return [f for f in r.stdout.split("\0") if f and (root / f).is_file()]


class Worker:
    """One copy of the tree with its own native build, where mutants are applied one at a time."""

    def __init__(self, root: Path, tree: Path) -> None:
        self.root = root
        self.tree = tree
        self.build = tree / "build-native"  # inside the copy: the copy's own build, not the checkout's
        self.ctest_s = 0.0
        self.pytest_s = 0.0

    def sync(self) -> None:
        """Make the copy's files equal to the checkout's (unchanged files keep their mtime)."""
        wanted = set(_tree_files(self.root))
        for rel in wanted:
            src, dst = self.root / rel, self.tree / rel
            data = src.read_bytes()
            if dst.is_file() and dst.read_bytes() == data:
                continue
            dst.parent.mkdir(parents=True, exist_ok=True)
            dst.write_bytes(data)
            shutil.copymode(src, dst)

    def env(self) -> dict[str, str]:
        env = dict(os.environ)
        env["CRANE_FW_LIB"] = str(self.build / "firmware/ports/native/libcrane_fw.so")
        env["PYTHONPATH"] = str(self.tree) + os.pathsep + env.get("PYTHONPATH", "")
        env["PYTHONDONTWRITEBYTECODE"] = "1"
        return env

    def configure(self) -> None:
        """Configure (Ninja) and build the copy; raise RuntimeError with cmake's output on failure."""
        if not (self.build / "CMakeCache.txt").is_file():
            rc, out = _run(["cmake", "-G", "Ninja", "-S", str(self.tree), "-B", str(self.build),
                            "-DCRANE_PORT=native", "-DCMAKE_BUILD_TYPE=Debug"], self.tree, 300)
            if rc != 0:
                raise RuntimeError(f"configuring {self.build} failed:\n{out}")
        rc, out = self._build(600)
        if rc != 0:
            raise RuntimeError(f"building the unmutated copy {self.build} failed:\n{out}")

    def _build(self, timeout_s: float) -> tuple[int | None, str]:
        # the default target: the library, the native executable and every cmocka test
        return _run(["cmake", "--build", str(self.build), "-j1"], self.tree, timeout_s)

    def _ctest(self, timeout_s: float) -> tuple[int | None, str]:
        return _run(["ctest", "--test-dir", str(self.build), "--stop-on-failure", "--output-on-failure",
                     "--timeout", str(int(timeout_s))], self.tree, timeout_s + 5)

    def _pytest(self, timeout_s: float) -> tuple[int | None, str]:
        return _run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "--no-header",
                     *(f"--ignore={p}" for p in PYTEST_IGNORE), *PYTEST_PATHS], self.tree, timeout_s,
                    self.env())

    def baseline(self) -> None:
        """Run the tests on the unmutated copy (they must pass); remember how long they take."""
        t = time.monotonic()
        rc, out = self._ctest(300)
        self.ctest_s = time.monotonic() - t
        if rc != 0:
            raise RuntimeError(f"ctest fails on the unmutated code:\n{out[-3000:]}")
        t = time.monotonic()
        rc, out = self._pytest(900)
        self.pytest_s = time.monotonic() - t
        if rc != 0:
            raise RuntimeError(f"pytest fails on the unmutated code:\n{out[-3000:]}")
        rc, out = _run([sys.executable, "-c", "import hil.firmware as f; print(f.REPO_ROOT)"], self.tree, 120, self.env())
        if rc != 0 or Path(out.strip().splitlines()[-1] if out.strip() else "").resolve() != self.tree.resolve():
            raise RuntimeError(f"the tests in {self.tree} would not import that copy's hil package: {out.strip()}")

    def run(self, m: Mutant, original: str) -> Result:
        """Apply m to the copy, rebuild, test kill-fast; the copy's file is restored whatever happens."""
        path = self.tree / SRC_REL / m.file
        t0 = time.monotonic()
        try:
            path.write_text(m.apply(original), encoding="utf-8")
            rc, out = self._build(300)
            if rc != 0:
                return Result(m, "compile-error", "build", _first_error(out), time.monotonic() - t0)
            if f"{m.file}.o" not in out:
                raise RuntimeError(f"the build did not recompile {m.file} for {m.ident}:\n{out}")
            ctest_limit = max(10.0, 20.0 * self.ctest_s)
            rc, out = self._ctest(ctest_limit)
            if rc is None:
                return Result(m, "killed", "timeout:ctest", "", time.monotonic() - t0)
            if rc != 0:
                return Result(m, "killed", "ctest", _first_ctest_failure(out), time.monotonic() - t0)
            rc, out = self._pytest(max(90.0, 6.0 * self.pytest_s))
            if rc is None:
                return Result(m, "killed", "timeout:pytest", "", time.monotonic() - t0)
            if rc != 0:
                return Result(m, "killed", "pytest", _first_pytest_failure(out), time.monotonic() - t0)
            return Result(m, "survived", "", "", time.monotonic() - t0)
        finally:
            path.write_text(original, encoding="utf-8")


def _first_error(out: str) -> str:
    m = re.search(r"error: (.*)", out)
    return m.group(1)[:120] if m else "build failed"


def _first_ctest_failure(out: str) -> str:
    m = re.search(r"The following tests FAILED:\s*\n\s*\d+ - (\S+)", out)
    if m:
        return m.group(1)
    m = re.search(r"\d+/\d+ Test +#\d+: (\S+) \.+\*{0,3}(?:Failed|Exception|Timeout)", out)
    return m.group(1) if m else ""


def _first_pytest_failure(out: str) -> str:
    m = re.search(r"^(?:FAILED|ERROR) (\S+)", out, re.MULTILINE)
    return m.group(1) if m else ""


# ---------------------------------------------------------------- report


def kill_rate(results: Sequence[Result]) -> float | None:
    """Killed / (run - compile errors), in percent (equivalents are never run); None when nothing counts."""
    killed = sum(1 for r in results if r.status == "killed")
    counted = sum(1 for r in results if r.status != "compile-error")
    return 100.0 * killed / counted if counted else None


def report(results: Sequence[Result], n_total: int, n_equiv: int, sampled: bool) -> str:
    """The summary: totals, the kill rate, and every survivor with its source line."""
    killed = [r for r in results if r.status == "killed"]
    survived = [r for r in results if r.status == "survived"]
    errors = [r for r in results if r.status == "compile-error"]
    timeouts = [r for r in killed if r.step.startswith("timeout")]
    rate = kill_rate(results)
    lines = [
        f"mutants: {n_total} generated, {n_equiv} listed equivalent"
        + (f", {len(results)} sampled and run" if sampled else f", {len(results)} run"),
        f"killed: {len(killed)} (of which {len(timeouts)} by timeout)  survived: {len(survived)}  "
        f"equivalent: {n_equiv}  compile-error: {len(errors)}",
        f"kill rate: {'n/a' if rate is None else f'{rate:.1f} %'} = killed {len(killed)} / "
        f"({len(results)} run - {len(errors)} compile errors)"
        + ("" if sampled else f" = killed / ({n_total} total - {len(errors)} compile errors - {n_equiv} equivalents)"),
    ]
    if survived:
        lines.append("survivors:")
        for r in sorted(survived, key=lambda r: (r.mutant.file, r.mutant.start)):
            m = r.mutant
            lines.append(f"  {m.ident}  {m.description}{_nth(m)}    | {m.function}: {m.line_text}")
    return "\n".join(lines)


# ---------------------------------------------------------------- CLI


def _nth(m: Mutant) -> str:
    return f" (nth {m.nth})" if m.nth > 1 else ""


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="tools/mutate_c.py", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--jobs", type=int, default=2, help="parallel mutant jobs (worker copies), default 2")
    p.add_argument("--sample", type=int, default=0, metavar="N",
                   help="run a fixed random sample of N mutants (0: all), drawn with --seed")
    p.add_argument("--seed", type=int, default=11, help="seed of the sample (default 11)")
    p.add_argument("--min-kill-rate", type=float, default=90.0, metavar="PCT",
                   help="exit 1 when the kill rate is below PCT percent (default 90)")
    p.add_argument("--file", action="append", default=[], metavar="NAME",
                   help="only mutants of this source file (e.g. fw_radio.c); repeatable")
    p.add_argument("--only", action="append", default=[], metavar="ID",
                   help="only the mutant with this id (as printed); repeatable")
    p.add_argument("--equivalents", type=Path, default=EQUIVALENTS, help="the equivalents file")
    p.add_argument("--workdir", type=Path, default=ROOT / "build-mutation",
                   help="where the worker copies and their builds live (default build-mutation/)")
    p.add_argument("--list", action="store_true", help="print the mutants (id, mutation, line) and exit")
    p.add_argument("--check-equivalents", action="store_true",
                   help="run only the listed equivalents; exit 1 if any is killed or fails to compile "
                        "(then it is not equivalent: remove it from the list)")
    p.add_argument("--log", type=Path, default=None, help="also write one line per mutant outcome here")
    p.add_argument("--results", type=Path, default=None, help="write every outcome here (JSON)")
    p.add_argument("--resume", type=Path, default=None, metavar="JSON",
                   help="reuse the kills and compile errors of an earlier --results file whose source files "
                        "are unchanged (tests may only have been added), run only the rest")
    a = p.parse_args(argv)
    a.workdir = a.workdir.resolve()   # the builds run inside the copies: a relative path would be theirs
    if a.jobs < 1 or a.sample < 0 or not 0.0 <= a.min_kill_rate <= 100.0:
        p.error("--jobs must be >= 1, --sample >= 0 and --min-kill-rate within 0..100")
    return a


def select(mutants: Sequence[Mutant], equivalents: Sequence[Equivalent], a: argparse.Namespace
           ) -> tuple[list[Mutant], list[Mutant]]:
    """(mutants to run, mutants excluded as listed equivalents), after --file, --only and --sample."""
    pool = [m for m in mutants if (not a.file or m.file in a.file) and (not a.only or m.ident in a.only)]
    if a.sample and a.sample < len(pool):
        # drawn from every mutant's id, equivalents included (then set aside), so the sample
        # stays the same when entries are added to the equivalents file
        pool = random.Random(a.seed).sample(sorted(pool, key=lambda m: m.ident), a.sample)
        pool.sort(key=lambda m: (m.file, m.start))
    equiv = [m for m in pool if any(e.matches(m) for e in equivalents)]
    run = [m for m in pool if m not in equiv]
    return run, equiv


def main(argv: Sequence[str] | None = None) -> int:
    a = parse_args(argv)
    try:
        equivalents = load_equivalents(a.equivalents)
    except ValueError as exc:
        print(f"mutate_c: {exc}", file=sys.stderr)
        return EXIT_USAGE
    mutants = all_mutants(ROOT)
    stale = [e for e in equivalents if not any(e.matches(m) for m in mutants)]
    full = not (a.sample or a.file or a.only or a.list)
    for e in stale:
        print(f"mutate_c: {'' if full else 'warning: '}stale equivalents entry (matches no mutant): "
              f"{e.file}: {e.function}: {e.line!r}: {e.mutation}", file=sys.stderr)
    if stale and full:
        return EXIT_USAGE  # a full run's figure names its equivalents exactly
    known = {m.ident for m in mutants}
    if any(i not in known for i in a.only):
        print(f"mutate_c: unknown mutant id(s): {', '.join(i for i in a.only if i not in known)}", file=sys.stderr)
        return EXIT_USAGE
    todo, equiv = select(mutants, equivalents, a)
    n_selected = len(todo) + len(equiv)
    if a.check_equivalents:
        todo, equiv = equiv, []
    if a.list:
        for m in todo:
            print(f"{m.ident}  {m.description}{_nth(m)}    | {m.function}: {m.line_text}")
        for m in equiv:
            print(f"{m.ident}  {m.description}{_nth(m)}    | {m.function}: {m.line_text}    [equivalent]")
        return EXIT_OK
    originals = {p.name: p.read_text(encoding="utf-8") for p in (ROOT / SRC_REL).glob("*.c")}
    digests = {name: hashlib.sha1(text.encode()).hexdigest() for name, text in originals.items()}
    reused: list[Result] = []
    if a.resume:
        try:
            prev = {r["id"]: r for r in json.loads(a.resume.read_text(encoding="utf-8"))["results"]}
        except (OSError, ValueError, KeyError) as exc:
            print(f"mutate_c: cannot read {a.resume}: {exc}", file=sys.stderr)
            return EXIT_USAGE
        keep = []
        for m in todo:
            r = prev.get(m.ident)
            if r and r["status"] in ("killed", "compile-error") and r["file_sha1"] == digests[m.file]:
                reused.append(Result(m, r["status"], r["step"], r["detail"], 0.0))
            else:
                keep.append(m)
        print(f"mutate_c: reusing {len(reused)} outcomes of {a.resume}", flush=True)
        todo = keep
    jobs = max(1, min(a.jobs, len(todo) or 1))
    workers = [Worker(ROOT, a.workdir / f"w{i}") for i in range(jobs)]
    t_start = time.monotonic()
    try:
        for w in workers:
            w.sync()
        with ThreadPoolExecutor(jobs) as setup:  # the copies build side by side
            for f in [setup.submit(w.configure) for w in workers]:
                f.result()
        workers[0].baseline()
        for w in workers[1:]:
            w.ctest_s, w.pytest_s = workers[0].ctest_s, workers[0].pytest_s
    except RuntimeError as exc:
        print(f"mutate_c: {exc}", file=sys.stderr)
        return EXIT_USAGE
    print(f"mutate_c: {len(todo)} mutants to run on {jobs} job(s); unmutated tests take "
          f"ctest {workers[0].ctest_s:.1f} s + pytest {workers[0].pytest_s:.1f} s", flush=True)

    lock = threading.Lock()
    stop = threading.Event()  # set on Ctrl-C: each job ends after its current mutant (file restored)
    queue: Iterator[Mutant] = iter(todo)
    results: list[Result] = []
    log = a.log.open("w", encoding="utf-8") if a.log else None

    def work(w: Worker) -> None:
        while not stop.is_set():
            with lock:
                m = next(queue, None)
            if m is None:
                return
            r = w.run(m, originals[m.file])
            with lock:
                results.append(r)
                line = (f"[{len(results)}/{len(todo)}] {r.status:13s} {r.step:14s} {m.ident}  {m.description}"
                        f"  {r.detail}  ({r.seconds:.1f} s)")
                print(line, flush=True)
                if log:
                    log.write(line + "\n")
                    log.flush()

    def write_results(done: list[Result]) -> None:
        if a.results:
            a.results.write_text(json.dumps({"results": [
                {"id": r.mutant.ident, "file": r.mutant.file, "line": r.mutant.line, "operator": r.mutant.operator,
                 "mutation": r.mutant.description, "function": r.mutant.function, "line_text": r.mutant.line_text,
                 "status": r.status,
                 "step": r.step, "detail": r.detail, "seconds": round(r.seconds, 2),
                 "file_sha1": digests[r.mutant.file]} for r in done]}, indent=1), encoding="utf-8")

    def interrupt(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    # SIGTERM (a CI's or a script's kill) stops like Ctrl-C, and Ctrl-C works also where the shell
    # started the run in the background with SIGINT ignored: either way the outcomes so far are kept
    handlers = {sig: signal.signal(sig, interrupt) for sig in (signal.SIGTERM, signal.SIGINT)}
    pool = ThreadPoolExecutor(jobs)
    try:
        futures = [pool.submit(work, w) for w in workers]
        pending = set(futures)
        while pending:  # short waits: a signal that reached a worker thread is still handled here
            _, pending = futures_wait(pending, timeout=0.2)
        for f in futures:
            f.result()
    except KeyboardInterrupt:
        stop.set()
        print("mutate_c: interrupted; finishing the mutants in progress", file=sys.stderr)
        pool.shutdown(wait=True)
        # a stopped run keeps what it has done: --resume continues from it
        write_results(reused + results)
        if a.results:
            print(f"mutate_c: {len(reused) + len(results)} outcomes written to {a.results} (--resume it)",
                  file=sys.stderr)
        return EXIT_USAGE
    except RuntimeError as exc:
        stop.set()
        pool.shutdown(wait=True)
        print(f"mutate_c: {exc}", file=sys.stderr)
        return EXIT_USAGE
    finally:
        pool.shutdown(wait=True)
        for sig, h in handlers.items():
            signal.signal(sig, h)
        if log:
            log.close()
    results = reused + results
    write_results(results)
    if not a.check_equivalents:
        print(report(results, len(mutants) if not (a.file or a.only) else n_selected, len(equiv),
                     bool(a.sample)))
    print(f"time: {time.monotonic() - t_start:.0f} s")
    if a.check_equivalents:
        wrong = [r for r in results if r.status != "survived"]
        for r in wrong:
            print(f"mutate_c: listed as equivalent but {r.status} ({r.step} {r.detail}): {r.mutant.ident}  "
                  f"{r.mutant.description}    | {r.mutant.function}: {r.mutant.line_text}", file=sys.stderr)
        print(f"equivalents checked: {len(results)}, survived {len(results) - len(wrong)}, not equivalent {len(wrong)}")
        return EXIT_BELOW_TARGET if wrong else EXIT_OK
    rate = kill_rate(results)
    if rate is None or rate < a.min_kill_rate:
        print(f"mutate_c: kill rate below the target {a.min_kill_rate:.0f} %", file=sys.stderr)
        return EXIT_BELOW_TARGET
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
