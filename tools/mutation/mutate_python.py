"""Mutation testing of the Python code: cosmic-ray's operators, our runner and equivalents list.

cosmic-ray (https://cosmic-ray.readthedocs.io) finds the mutation sites and writes each mutant to
disk; this script chooses the operators (realistic single-line bugs, ``tools/mutation/python.toml``),
runs each mutant's module's own tests (``-x``) in one of ``--workers`` private copies of the tree
(so two mutants never share a file), and reports per package::

    total  equivalent  killed  survived  kill rate = killed / (total - equivalent)

Mutants listed in ``tools/mutation/equivalents/*.toml`` (module, operator, the source line
the mutant changes, its index among identical sites, and why it is equivalent) are not run and are
left out of the rate. Entries that match no mutant are reported (and fail a full run), so the list
cannot go stale silently.

Commands::

    python tools/mutation/mutate_python.py list   [--package P] [--module M]
    python tools/mutation/mutate_python.py full   [--package P] [--module M] [--workers N]
    python tools/mutation/mutate_python.py sample [--seed S] [--size N] [--workers N]

``full`` runs every mutant (hours of CPU; see docs/testing.md); ``sample`` runs a fixed random
sample (seeded, from the sorted mutant keys) and fails when its kill rate is below the target.

Exit codes: 0 the kill rate meets the target (``list``: always), 1 kill rate below the target,
2 bad arguments or configuration, 3 an unmutated module's tests fail (baseline).
"""
from __future__ import annotations

import argparse
import dataclasses
import difflib
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import tomllib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

EXIT_OK = 0
EXIT_BELOW_TARGET = 1
EXIT_USAGE = 2
EXIT_BASELINE = 3

ROOT = Path(__file__).resolve().parents[2]
#: outcomes that --survivors-of runs again: survivors, and what a stopped run did not finish
RERUN = ("survived", "not-run", "error")
#: outcomes that --continue runs: only what a stopped run did not finish
UNFINISHED = ("not-run", "error")
#: a mutant whose tests time out runs once more with this many times the timeout (docs/testing.md)
RETRY_FACTOR = 3.0
#: set for a full run only: the sample's verdict cannot fail by a false kill, only be slower
RETRY_TIMEOUTS = threading.Event()
CONFIG = ROOT / "tools" / "mutation" / "python.toml"
EQUIVALENTS = ROOT / "tools" / "mutation" / "equivalents"  # one TOML file per module
OUT_DIR = ROOT / "build-mutation"


@dataclasses.dataclass(frozen=True)
class Mutant:
    """One mutation: cosmic-ray's (module, operator, occurrence) plus a stable description."""

    module: str  # path relative to the repository root
    package: str
    operator: str  # cosmic-ray operator name, e.g. core/ReplaceComparisonOperator_Lt_LtE
    occurrence: int  # cosmic-ray's index of this site among the operator's sites in the module
    line_no: int
    line: str  # the stripped source line the mutation starts on
    nth: int  # index among mutants with the same (module, operator, line)
    function: str | None

    @property
    def key(self) -> str:
        """Stable identifier: survives edits elsewhere in the module."""
        return f"{self.module}|{self.operator}|{self.line}|{self.nth}"

    @property
    def label(self) -> str:
        short = self.operator.split("/")[-1]
        return f"{self.module}:{self.line_no} {short}#{self.nth} in {self.function or '<module>'}"


@dataclasses.dataclass
class Result:
    mutant: Mutant
    outcome: str  # killed | survived | timeout | no-mutation | error
    seconds: float
    diff: str = ""
    covered: bool = True  # False: no test executes the mutated statement (survived unrun)


def _die(msg: str, code: int = EXIT_USAGE) -> None:
    print(f"mutate_python: {msg}", file=sys.stderr)
    raise SystemExit(code)


def load_config() -> dict:
    """The operators, the modules with their tests and timeouts, the sample's seed/size/target."""
    try:
        cfg = tomllib.loads(CONFIG.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        _die(f"cannot read {CONFIG}: {exc}")
    for mod in cfg.get("module", []):
        for key in ("path", "package", "tests", "timeout_s"):
            if key not in mod:
                _die(f"{CONFIG.name}: module entry {mod.get('path', '?')} lacks '{key}'")
        if not (ROOT / mod["path"]).is_file():
            _die(f"{CONFIG.name}: no such module {mod['path']}")
        for t in mod["tests"]:
            if not (ROOT / t.split("::")[0]).exists():
                _die(f"{CONFIG.name}: {mod['path']}: no such test file {t}")
    return cfg


def load_equivalents() -> list[dict]:
    """The recorded equivalent mutants (every ``*.toml`` of ``EQUIVALENTS``); each must say why."""
    entries: list[dict] = []
    for path in sorted(EQUIVALENTS.glob("*.toml")):
        try:
            entries += tomllib.loads(path.read_text(encoding="utf-8")).get("equivalent", [])
        except (OSError, tomllib.TOMLDecodeError) as exc:
            _die(f"cannot read {path}: {exc}")
        for e in entries:
            for key in ("module", "operator", "line", "reason"):
                if not e.get(key):
                    _die(f"{path.name}: entry {e} lacks '{key}'")
            e.setdefault("nth", 0)
    return entries


def equivalent_key(entry: dict) -> str:
    return f"{entry['module']}|{entry['operator']}|{entry['line']}|{entry['nth']}"


def _annotation_ranges(nodes: list) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    """Source ranges of the type annotations (parameters, returns, annotated assignments)."""
    out = []
    for node in nodes:
        ann = None
        if node.type == "param" or node.type in ("funcdef", "lambdef"):
            ann = getattr(node, "annotation", None)
        elif node.type == "annassign":
            ann = node.children[1]
        if ann is not None:
            out.append((ann.start_pos, ann.end_pos))
    return out


def _counted(op_name: str, node, start, annotations) -> bool:
    """Whether a cosmic-ray site is a mutant we run.

    Not: sites inside type annotations (never evaluated: the modules use
    ``from __future__ import annotations`` or only evaluate them into ``__annotations__``), the
    bare ``*`` that starts keyword-only parameters (cosmic-ray takes it for a multiplication),
    and NumberReplacer on non-integer literals (0.05 -> 1.05 is no realistic bug; off-by-one is
    about counts, indices, widths and exponents).
    """
    if any(a <= start < b for a, b in annotations):
        return False
    if node.type == "operator" and node.parent is not None and node.parent.type in (
            "parameters", "lambdef", "varargslist"):
        return False
    if op_name == "core/NumberReplacer":
        try:
            return isinstance(eval(node.value), int)  # noqa: S307 - a parsed numeric literal
        except Exception:  # noqa: BLE001
            return False
    return True


def enumerate_mutants(cfg: dict, modules: list[dict]) -> list[Mutant]:
    """Every mutation site of the configured operators in ``modules``, in cosmic-ray's order."""
    import cosmic_ray.plugins
    from cosmic_ray.ast import ast_nodes, get_ast_from_path
    from cosmic_ray.ast.ast_query import ASTQuery

    known = set(cosmic_ray.plugins.operator_names())
    for op in cfg["run"]["operators"]:
        if op not in known:
            _die(f"{CONFIG.name}: unknown cosmic-ray operator {op}")
    out: list[Mutant] = []
    for mod in modules:
        path = ROOT / mod["path"]
        lines = path.read_text(encoding="utf-8").splitlines()
        tree = get_ast_from_path(path)
        nodes = list(ast_nodes(tree))
        annotations = _annotation_ranges(nodes)
        for op_name in cfg["run"]["operators"]:
            op = cosmic_ray.plugins.get_operator(op_name)()
            seen: dict[str, int] = {}
            occurrence = 0
            for node in nodes:
                for start, _end in op.mutation_positions(node):
                    occurrence += 1
                    if not _counted(op_name, node, start, annotations):
                        continue
                    line = lines[start[0] - 1].strip()
                    nth = seen.get(line, 0)
                    seen[line] = nth + 1
                    out.append(Mutant(mod["path"], mod["package"], op_name, occurrence - 1,
                                      start[0], line, nth, ASTQuery(node).get_definition_name()))
    return out


def make_copy(dest: Path) -> None:
    """A private copy of the tracked tree (plus untracked files not ignored) at ``dest``.

    The firmware build trees (``build-*``) are linked, not copied.
    """
    files = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                           cwd=ROOT, capture_output=True, check=True).stdout.split(b"\0")
    for rel in files:
        if not rel:
            continue
        src = ROOT / rel.decode()
        if not src.is_file():
            continue
        dst = dest / rel.decode()
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, dst)
    for build in ROOT.glob("build-*"):  # firmware builds: C code, not mutated here; share them
        if build.is_dir() and build.name != OUT_DIR.name:
            (dest / build.name).symlink_to(build, target_is_directory=True)


@dataclasses.dataclass
class Selection:
    """Which tests to run for a mutant on each line of a module (from one coverage run)."""

    statements: list[int]  # first lines of the module's statements
    tests_by_line: dict[int, list[str]]  # statement line -> node ids that executed it
    whole_list: set[int]  # statement lines executed outside a test's call: run the whole list
    seconds: dict[str, float]  # node id -> its duration in the coverage run


NATIVE_LIB = Path("build-native/firmware/ports/native/libcrane_fw.so")


def _env(tree: Path) -> dict[str, str]:
    # numba's cache per tree: an unchanged kernel file is compiled once per tree, a mutated one
    # (a new source stamp) is recompiled from the mutated source. Bounds checked: numba does not
    # check indices by default, so a mutant that reads past an array (np.zeros(2) for a 3-vector,
    # hseg[3]) read whatever lay there and survived; checked, it raises IndexError, as the same
    # bug in numpy would (the unmutated kernel passes its tests so: the baseline run shows it)
    env = dict(os.environ, PYTHONPATH=str(tree), PYTHONDONTWRITEBYTECODE="1", MPLBACKEND="Agg",
               PYTHONHASHSEED="0", NUMBA_CACHE_DIR=str(tree / ".numba-cache"), NUMBA_BOUNDSCHECK="1")
    if (ROOT / NATIVE_LIB).is_file():  # the C core is not mutated here: share the native build
        env.setdefault("CRANE_FW_LIB", str(ROOT / NATIVE_LIB))
    return env


_RUNNING: set[subprocess.Popen] = set()
_STOP = threading.Event()


def _stop(*_args) -> None:
    """SIGTERM/SIGINT: run no further mutant, kill the running tests, exit (copies removed)."""
    _STOP.set()
    for server in list(_SERVERS.values()):  # SIGTERM: the server ends its running child's group
        if server.proc is not None and server.proc.poll() is None:
            server.proc.terminate()
    time.sleep(0.2)
    for proc in list(_RUNNING):
        if proc not in {sv.proc for sv in _SERVERS.values()}:
            try:
                os.killpg(proc.pid, 9)
            except OSError:
                pass


class TestServer:
    """``forkserver.py`` for one tree: the libraries imported once, one forked pytest per run.

    Saves the interpreter start, the library imports and pytest's start-up (about 2 s) on every
    mutant; the project's modules are still imported fresh from the tree by each run.
    """

    def __init__(self, tree: Path) -> None:
        self.tree = tree
        self.proc: subprocess.Popen | None = None

    def start(self) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, str(ROOT / "tools" / "mutation" / "forkserver.py")], cwd=self.tree,
            env=_env(self.tree), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL, text=True, start_new_session=True)
        _RUNNING.add(self.proc)
        if json.loads(self.proc.stdout.readline() or "{}").get("ready") is not True:
            raise RuntimeError(f"the test server of {self.tree} did not start")

    def run(self, tests: list[str], timeout_s: float) -> tuple[str, float]:
        """Run ``tests`` (-x): ('passed' | 'failed' | 'timeout', seconds)."""
        for attempt in (0, 1):
            if _STOP.is_set():
                return "stopped", 0.0
            if self.proc is None or self.proc.poll() is not None:
                self.start()
            try:
                self.proc.stdin.write(json.dumps({"tests": tests, "timeout_s": timeout_s}) + "\n")
                self.proc.stdin.flush()
                reply = self.proc.stdout.readline()
            except (BrokenPipeError, OSError):
                reply = ""
            if reply:
                r = json.loads(reply)
                return r["status"], float(r["seconds"])
            self.stop()  # the server died (killed from outside): start a new one, run again
        raise RuntimeError(f"the test server of {self.tree} keeps dying")

    def stop(self) -> None:
        if self.proc is not None:
            _RUNNING.discard(self.proc)
            if self.proc.poll() is None:
                self.proc.terminate()
                try:
                    self.proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    os.killpg(self.proc.pid, 9)
                    self.proc.wait()
            self.proc = None


_SERVERS: dict[Path, TestServer] = {}


def _pytest(tree: Path, tests: list[str], timeout_s: float, extra: list[str] = ()) -> tuple[str, float]:
    """Run pytest on ``tests`` in ``tree``: ('passed' | 'failed' | 'timeout', seconds).

    Through the tree's test server when it has one (``run_all`` starts them), else in a new
    interpreter.
    """
    server = _SERVERS.get(tree)
    if server is not None and not extra:
        return server.run(tests, timeout_s)
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *extra, *tests]
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, cwd=tree, env=_env(tree), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    _RUNNING.add(proc)
    try:
        rc = proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, 9)
        proc.wait()
        return "timeout", time.monotonic() - t0
    finally:
        _RUNNING.discard(proc)
    return ("passed" if rc == 0 else "failed"), time.monotonic() - t0


def coverage_selection(tree: Path, modules: list[dict],
                       package_tests: dict[str, list[str]]) -> dict[str, Selection]:
    """One pytest run under coverage with per-test contexts over the packages' test lists.

    ``package_tests``: the union of the test lists of every configured module of each package;
    any of them may kill a mutant of the package. For a mutant on line L the tests to run are
    those (of its package's list) that executed L's statement: a test that
    never executes the mutated statement cannot kill the mutant (modules whose code coverage
    cannot see, numba-jitted ones, set ``coverage = false`` and always run their whole list).
    """
    import xml.etree.ElementTree as ET

    import coverage

    wanted = [m for m in modules if m.get("coverage", True)]
    if not wanted:
        return {}
    tests = list(dict.fromkeys(t for pkg in sorted({m["package"] for m in wanted})
                               for t in package_tests.get(pkg, [])))
    pkgs = sorted({m["path"].split("/")[0] for m in wanted})
    data_file, junit = tree / ".coverage-mutation", tree / "junit-mutation.xml"
    env = dict(_env(tree), COVERAGE_FILE=str(data_file))
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--cov-context=test",
           "--cov-report=", f"--junitxml={junit}", *[f"--cov={p}" for p in pkgs], *tests]
    log = OUT_DIR / "coverage-run.log"  # pytest's report, kept: a failing baseline names its test
    log.parent.mkdir(parents=True, exist_ok=True)
    print(f"coverage run: {len(tests)} test files (pytest's output: {log})", flush=True)
    t0 = time.monotonic()
    with open(log, "w") as out:
        proc = subprocess.Popen(cmd, cwd=tree, env=env, stdout=out, stderr=subprocess.STDOUT,
                                start_new_session=True)
        _RUNNING.add(proc)
        try:
            rc = proc.wait()
        finally:
            _RUNNING.discard(proc)
    print(f"coverage run: exit {rc} in {time.monotonic() - t0:.0f} s", flush=True)
    if _STOP.is_set():
        _die("stopped by a signal during the coverage run; nothing written", EXIT_USAGE)
    if rc != 0:
        failed = [ln.split()[1] for ln in log.read_text(errors="replace").splitlines()
                  if ln.startswith(("FAILED ", "ERROR ")) and len(ln.split()) > 1]
        _die(f"the unmutated tests fail (baseline): {', '.join(failed) or 'see ' + str(log)}",
             EXIT_BASELINE)
    seconds: dict[str, float] = {}
    for case in ET.parse(junit).getroot().iter("testcase"):
        file = case.get("file") or (case.get("classname", "").replace(".", "/") + ".py")
        seconds[f"{file}::{case.get('name')}"] = float(case.get("time", 0.0))
    cov = coverage.Coverage(data_file=str(data_file))
    cov.load()
    data = cov.get_data()
    out = {}
    for m in wanted:
        path = str(tree / m["path"])
        statements = sorted(cov.analysis2(path)[1])
        by_line: dict[int, list[str]] = {}
        whole: set[int] = set()
        own = tuple(t.split("::")[0] for t in package_tests[m["package"]])
        for line, contexts in (data.contexts_by_lineno(path) or {}).items():
            for ctx in contexts:
                node, _, phase = ctx.rpartition("|")
                if node and not node.startswith(own):
                    continue
                if not node:
                    whole.add(line)  # executed at import or collection
                elif phase == "run":
                    by_line.setdefault(line, []).append(node)
                else:  # in a fixture's setup or teardown: run every test of that test file
                    by_line.setdefault(line, []).append(node.split("::")[0])
        out[m["path"]] = Selection(statements, by_line, whole, seconds)
    return out


def tests_for(mutant: Mutant, mod: dict, sel: Selection | None) -> tuple[list[str], float]:
    """The tests to run for ``mutant`` (fastest first) and their timeout in seconds.

    An empty list: no test executes the mutated statement, so the mutant survives unrun.
    """
    if sel is None:
        return list(mod["tests"]), float(mod["timeout_s"])
    import bisect
    i = bisect.bisect_right(sel.statements, mutant.line_no) - 1
    stmt = sel.statements[i] if i >= 0 else mutant.line_no
    if stmt in sel.whole_list:
        return list(mod["tests"]), float(mod["timeout_s"])
    nodes = list(dict.fromkeys(sel.tests_by_line.get(stmt, [])))
    files = {n for n in nodes if "::" not in n}
    nodes = [n for n in nodes if n.split("::")[0] not in files or "::" not in n]
    cost = {n: sel.seconds.get(n, sum(s for k, s in sel.seconds.items() if k.startswith(n + "::")))
            for n in nodes}
    nodes.sort(key=lambda n: cost[n])
    return nodes, min(float(mod["timeout_s"]), 30.0 + 4.0 * sum(cost.values()))


def run_mutant(tree: Path, mutant: Mutant, mod: dict, sel: Selection | None) -> Result:
    """Apply ``mutant`` in ``tree`` (cosmic-ray writes it and restores the file), run the tests."""
    import cosmic_ray.plugins
    from cosmic_ray.mutating import use_mutation

    op = cosmic_ray.plugins.get_operator(mutant.operator)()
    path = tree / mutant.module
    tests, timeout_s = tests_for(mutant, mod, sel)
    t0 = time.monotonic()
    try:
        with use_mutation(path, op, mutant.occurrence) as (original, mutated):
            if mutated is None:
                return Result(mutant, "no-mutation", 0.0)
            diff = "".join(line for line in difflib.unified_diff(
                original.splitlines(True), mutated.splitlines(True), n=0)
                if line[:1] in "+-" and line[:3] not in ("+++", "---"))
            if not tests:
                return Result(mutant, "survived", 0.0, diff, covered=False)
            status, _ = _pytest(tree, tests, timeout_s)
            if status == "timeout" and RETRY_TIMEOUTS.is_set() and not _STOP.is_set():
                # a busy host can make a slow test overrun: only a second run with
                # RETRY_FACTOR x the time that still does not end counts as a hang (killed)
                status, _ = _pytest(tree, tests, RETRY_FACTOR * timeout_s)
    except Exception as exc:  # noqa: BLE001 - a mutant that breaks the runner is reported
        return Result(mutant, "error", time.monotonic() - t0, repr(exc))
    outcome = {"passed": "survived", "failed": "killed", "timeout": "timeout"}.get(status, "not-run")
    return Result(mutant, outcome, time.monotonic() - t0, diff)


def run_all(mutants: list[Mutant], modules: dict[str, dict], workers: int,
            use_coverage: bool = True, package_tests: dict[str, list[str]] | None = None,
            use_server: bool = True) -> list[Result]:
    """Run ``mutants`` on ``workers`` private tree copies; print progress as it goes."""
    base = Path(tempfile.mkdtemp(prefix="crane-mutpy-"))
    trees = [base / f"w{i}" for i in range(workers)]
    try:
        for tree in trees:
            make_copy(tree)
        needed = [modules[p] for p in sorted({m.module for m in mutants})]
        selections = coverage_selection(trees[0], needed, package_tests or {}) \
            if use_coverage else {}
        for mod in needed if use_coverage else ():
            if mod["path"] not in selections:
                status, secs = _pytest(trees[0], mod["tests"], 4 * mod["timeout_s"])
                print(f"baseline {mod['path']}: {status} in {secs:.1f} s", flush=True)
                if status != "passed":
                    _die(f"the unmutated tests of {mod['path']} fail (baseline)", EXIT_BASELINE)
        if use_server:
            for tree in trees:
                _SERVERS[tree] = TestServer(tree)
                _SERVERS[tree].start()
        free = list(trees)
        lock = threading.Lock()
        done: list[Result] = []

        def job(m: Mutant) -> Result:
            if _STOP.is_set():
                return Result(m, "not-run", 0.0)
            with lock:
                tree = free.pop()
            try:
                r = run_mutant(tree, m, modules[m.module], selections.get(m.module))
            finally:
                with lock:
                    free.append(tree)
            if _STOP.is_set():  # its tests were killed by the stop: no outcome
                return Result(m, "not-run", 0.0)
            with lock:
                done.append(r)
                mark = {"killed": ".", "timeout": "T", "survived": "S" if r.covered else "U"}.get(
                    r.outcome, "?")
                print(f"[{len(done)}/{len(mutants)}] {mark} {r.seconds:5.1f}s {m.label}",
                      flush=True)
            return r

        with ThreadPoolExecutor(max_workers=workers) as pool:
            return list(pool.map(job, mutants))
    finally:
        for tree in trees:
            server = _SERVERS.pop(tree, None)
            if server is not None:
                server.stop()
        for proc in list(_RUNNING):
            try:
                os.killpg(proc.pid, 9)
            except OSError:
                pass
        shutil.rmtree(base, ignore_errors=True)


def summarize(results: list[Result], equivalent: list[Mutant], packages: list[str]) -> dict:
    """Per package: total, equivalent, killed (timeouts count as killed), survived, rate."""
    rows = {}
    for pkg in packages + ["all"]:
        rs = [r for r in results if pkg == "all" or r.mutant.package == pkg]
        eq = [m for m in equivalent if pkg == "all" or m.package == pkg]
        ran = [r for r in rs if r.outcome in ("killed", "timeout", "survived")]
        killed = sum(r.outcome in ("killed", "timeout") for r in ran)
        survived = sum(r.outcome == "survived" for r in ran)
        other = len(rs) - len(ran)
        rows[pkg] = {"total": len(rs) + len(eq), "equivalent": len(eq), "killed": killed,
                     "survived": survived, "not_run": other,
                     "kill_rate": killed / len(ran) if ran else None}
    return rows


def print_table(rows: dict) -> None:
    print(f"{'package':10} {'total':>6} {'equiv':>6} {'killed':>7} {'survived':>9} "
          f"{'other':>6} {'kill rate':>10}")
    for pkg, r in rows.items():
        rate = "-" if r["kill_rate"] is None else f"{100 * r['kill_rate']:.1f} %"
        print(f"{pkg:10} {r['total']:6d} {r['equivalent']:6d} {r['killed']:7d} "
              f"{r['survived']:9d} {r['not_run']:6d} {rate:>10}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("command", choices=["list", "full", "sample"])
    ap.add_argument("--package", action="append", help="only this package (repeatable)")
    ap.add_argument("--module", action="append", help="only this module path (repeatable)")
    ap.add_argument("--workers", type=int, help="parallel test processes (default from config)")
    ap.add_argument("--seed", type=int, help="sample seed (default from config)")
    ap.add_argument("--size", type=int, help="sample size (default from config)")
    ap.add_argument("--per-package", type=int,
                    help="sample: this many mutants from each package instead of --size overall")
    ap.add_argument("--no-coverage", action="store_true",
                    help="full: run each module's whole test list (no selection by coverage)")
    ap.add_argument("--no-server", action="store_true",
                    help="start a new interpreter for every mutant's tests (slower; the test"
                         " server forks one from a parent that imported the libraries once)")
    ap.add_argument("--target", type=float, help="kill-rate target, 0..1 (default from config)")
    ap.add_argument("--json", type=Path, help="write results here (default build-mutation/)")
    ap.add_argument("--survivors-of", type=Path, metavar="RESULTS",
                    help="full: rerun only the mutants that survived (or were not finished) in"
                         " RESULTS (a results file of an earlier full run, also of a stopped one);"
                         " the others keep their outcome there (only right when tests were added,"
                         " not changed)")
    ap.add_argument("--continue", dest="continue_of", type=Path, metavar="RESULTS",
                    help="full: run only the mutants a stopped run (RESULTS) did not finish; every"
                         " other outcome, survivors too, is kept (right when no test changed since)")
    args = ap.parse_args(argv)
    if args.survivors_of and args.continue_of:
        _die("--survivors-of and --continue: give one", EXIT_USAGE)

    cfg = load_config()
    run_cfg = cfg.get("run", {})
    workers = args.workers or int(run_cfg.get("workers", 2))
    target_key = "sample_target_kill_rate" if args.command == "sample" else "target_kill_rate"
    target = args.target if args.target is not None else float(run_cfg[target_key])
    if workers < 1 or not 0.0 <= target <= 1.0:
        _die("--workers must be >= 1 and --target within 0..1")
    modules = [m for m in cfg["module"]
               if (not args.package or m["package"] in args.package)
               and (not args.module or m["path"] in args.module)]
    if not modules:
        _die("no module matches --package/--module")
    by_path = {m["path"]: m for m in modules}
    packages = sorted({m["package"] for m in modules})

    mutants = enumerate_mutants(cfg, modules)
    entries = load_equivalents()
    eq_keys = {equivalent_key(e) for e in entries if e["module"] in by_path}
    all_keys = {m.key for m in mutants}
    stale = sorted(eq_keys - all_keys)
    equivalent = [m for m in mutants if m.key in eq_keys]
    todo = [m for m in mutants if m.key not in eq_keys]

    if args.command == "list":
        for pkg in packages:
            n = sum(m.package == pkg for m in mutants)
            e = sum(m.package == pkg for m in equivalent)
            print(f"{pkg:10} {n:6d} mutants, {e} listed equivalent")
        for k in stale:
            print(f"stale equivalent (matches no mutant): {k}")
        return EXIT_OK

    if args.command == "sample":
        seed = args.seed if args.seed is not None else int(run_cfg["sample_seed"])
        size = args.size if args.size is not None else int(run_cfg["sample_size"])
        scope = set(run_cfg.get("sample_packages", packages))
        # rank by a hash of (seed, key): a mutant is in the sample or not by its own key, so an
        # edit elsewhere (new or removed mutants) leaves the rest of the sample as it was
        def rank(m: Mutant) -> str:
            return hashlib.sha256(f"{seed}|{m.key}".encode()).hexdigest()
        pool = sorted((m for m in todo if m.package in scope), key=rank)
        per_package = args.per_package or int(run_cfg.get("sample_per_package", 0))
        if per_package and args.size is None:
            todo = []
            for pkg in sorted(scope):
                todo += [m for m in pool if m.package == pkg][:per_package]
        else:
            todo = pool[:size]
        print(f"sample: {len(todo)} of {len(pool)} mutants (seed {seed}), target "
              f"{100 * target:.0f} %", flush=True)
        equivalent = []

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    if args.command == "full":
        RETRY_TIMEOUTS.set()
    previous: list[Result] = []
    earlier = args.survivors_of or args.continue_of
    if args.command == "full" and earlier:
        rerun = RERUN if args.survivors_of else UNFINISHED
        flag = "--survivors-of" if args.survivors_of else "--continue"
        try:
            old = {r["key"]: r for r in json.loads(earlier.read_text())["results"]}
        except (OSError, ValueError, KeyError) as exc:
            _die(f"cannot read {flag} {earlier}: {exc}")
        by_key = {m.key: m for m in todo}
        previous = [Result(by_key[k], r["outcome"], r["seconds"], r["diff"], r.get("covered", True))
                    for k, r in old.items() if k in by_key and r["outcome"] not in rerun]
        todo = [m for m in todo if m.key in old and old[m.key]["outcome"] in rerun]
        missing = len(by_key) - len(previous) - len(todo)
        what = "survivors or unfinished mutants" if args.survivors_of else "unfinished mutants"
        print(f"rerun: {len(todo)} {what} of {earlier}; "
              f"{len(previous)} kept"
              + (f"; {missing} mutants not in it are not run" if missing else ""), flush=True)
    # the sample runs each mutant's whole module list (-x): no coverage run first, which would
    # cost more than the sample; the full run selects the tests that execute the mutated line
    package_tests: dict[str, list[str]] = {}
    for m in cfg["module"]:
        package_tests.setdefault(m["package"], [])
        package_tests[m["package"]] += [t for t in m["tests"] if t not in package_tests[m["package"]]]
    results = previous + run_all(todo, by_path, workers,
                                 use_coverage=args.command == "full" and not args.no_coverage,
                                 package_tests=package_tests, use_server=not args.no_server)
    rows = summarize(results, equivalent, packages)
    print()
    print_table(rows)
    survivors = [r for r in results if r.outcome == "survived"]
    if survivors:
        print(f"\nsurvivors ({len(survivors)}):")
        for r in sorted(survivors, key=lambda r: (r.mutant.module, r.mutant.line_no)):
            print(f"  {r.mutant.label}{'' if r.covered else ' (no test executes it)'}\n    {r.diff.strip().replace(chr(10), chr(10) + '    ')}")
    errors = [r for r in results if r.outcome in ("error", "no-mutation")]
    for r in errors:
        print(f"not run ({r.outcome}): {r.mutant.label} {r.diff}")
    for k in stale:
        print(f"stale equivalent (matches no mutant): {k}")

    out = args.json or OUT_DIR / f"python-{args.command}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({
        "summary": rows,
        "results": [{"key": r.mutant.key, "label": r.mutant.label, "outcome": r.outcome,
                     "covered": r.covered, "seconds": round(r.seconds, 2), "diff": r.diff}
                    for r in results],
        "equivalent": [m.key for m in equivalent]}, indent=1), encoding="utf-8")
    print(f"\nresults: {out.relative_to(ROOT) if out.is_relative_to(ROOT) else out}")
    if _STOP.is_set():
        _die(f"stopped by a signal: the results so far are in {out} (the rest 'not-run'; "
             "--continue it runs them)", EXIT_USAGE)

    rate = rows["all"]["kill_rate"]
    if rate is None:
        _die("no mutant was run")
    if args.command == "full":
        failing = [p for p in packages
                   if rows[p]["kill_rate"] is not None and rows[p]["kill_rate"] < target]
        if failing or stale:
            print(f"below the {100 * target:.0f} % target: {', '.join(failing) or '-'}"
                  + (f"; {len(stale)} stale equivalents" if stale else ""))
            return EXIT_BELOW_TARGET
        return EXIT_OK
    if rate < target:
        print(f"sample kill rate {100 * rate:.1f} % is below the target {100 * target:.0f} %")
        return EXIT_BELOW_TARGET
    print(f"sample kill rate {100 * rate:.1f} % meets the target {100 * target:.0f} %")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
