"""The first call (issue 15): with ``auto`` and an empty numba cache, the numpy kernels answer at once while the
compiled kernels build in ONE detached background process (a lock in the cache folder); once it wrote its marker,
later calls and later processes use numba with the same numbers and load every kernel from the cache.

Real processes, a fresh ``NUMBA_CACHE_DIR`` each; no timing assertions (timings: benchmarks). The background
compilation takes 20 s to a few minutes on a busy two-core machine: it is done once for the module.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from powergrasp import backend
from powergrasp.errors import InputError
from powergrasp.optimize import optimize

from conftest import FIG6, ROOT, child_setup, cli_env, run_python

PACKAGE = ROOT / "src" / "powergrasp"
COMPILE_LIMIT = 1500.0  # s: the most the background compilation may take on a loaded machine

SCRIPT = r"""
import json, sys, time
t0 = time.perf_counter()
mode = sys.argv[1]
from powergrasp import load_grasp, optimize, backend
from powergrasp.cost import cost_for
g = load_grasp(sys.argv[2], sys.argv[3]).grasp
t1 = time.perf_counter()
sol = optimize(g)
out = {"V": sol.V, "backend": cost_for(g).backend, "numba_loaded": "numba" in sys.modules,
       "first_call_s": time.perf_counter() - t1, "total_s": time.perf_counter() - t0}
if mode == "wait":  # a long-running process: later calls switch to numba once the marker is there
    first = cost_for(g)
    t2 = time.perf_counter()
    while not backend.compiled_kernels_ready() and time.perf_counter() - t2 < float(sys.argv[4]):
        optimize(g)
        time.sleep(0.5)
    time.sleep(0.6)  # the marker is looked at twice a second
    sol2 = optimize(g)
    out.update(V2=sol2.V, backend2=cost_for(g).backend, first_kept=first.backend, kernels_kept=first.kernels.BACKEND,
               until_numba_s=time.perf_counter() - t0)
if mode in ("after", "explicit"):
    from powergrasp.control import simulate
    from powergrasp.controller import Controller
    from powergrasp.kernels import _numba
    from numba.core.dispatcher import Dispatcher
    simulate(g, controller=Controller(duration=0.03))
    simulate(g, controller=Controller(duration=0.03, method="gradient"))
    optimize(g, method="gradient")
    optimize(g, y0=sol.y)
    out["cache_misses"] = sorted(n for n, f in vars(_numba).items()
                                 if isinstance(f, Dispatcher) and sum(f.stats.cache_misses.values()))
print("RESULT " + json.dumps(out))
"""


def _env(cache: Path, **changes: str | None) -> dict[str, str]:
    return cli_env(**{"POWERGRASP_BACKEND": None, "NUMBA_CACHE_DIR": str(cache),
                      "POWERGRASP_NO_BACKGROUND_COMPILE": None, **changes})


def _start(mode: str, env: dict[str, str], *extra: object) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", SCRIPT, mode, *map(str, FIG6), *map(str, extra)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True,
                            env=env, cwd=ROOT, preexec_fn=child_setup())


def _result(p: subprocess.Popen, timeout: float) -> dict:
    out, err = p.communicate(timeout=timeout)
    assert p.returncode == 0, err[-3000:]
    lines = [ln for ln in out.splitlines() if ln.startswith("RESULT ")]
    assert lines, (out[-2000:], err[-2000:])
    return json.loads(lines[-1][len("RESULT "):])


def _package_files() -> set[str]:
    """Every file of the package except Python's own bytecode."""
    return {str(p.relative_to(PACKAGE)) for p in PACKAGE.rglob("*") if p.is_file() and p.suffix != ".pyc"}


def _starts(cache: Path) -> int:
    log = cache / "powergrasp-warmup.log"
    return sum(": start (" in ln for ln in log.read_text().splitlines()) if log.exists() else 0


@pytest.fixture(scope="module")
def numpy_V(fig6) -> float:
    return optimize(fig6, backend="numpy").V


@pytest.fixture(scope="module")
def warmed(tmp_path_factory) -> dict:
    """Three processes start together on an empty cache (one stays and keeps optimising); a fourth asks for numba
    explicitly while the compilation runs; everything is waited for."""
    cache = tmp_path_factory.mktemp("numba-cache")
    before = _package_files()
    env = _env(cache)
    procs = [_start("wait", env, COMPILE_LIMIT), _start("first", env), _start("first", env)]
    firsts = [_result(p, 300.0) for p in procs[1:]]
    deadline = time.monotonic() + 120.0
    while not _starts(cache) and time.monotonic() < deadline:
        time.sleep(0.2)
    explicit = _start("explicit", _env(cache, POWERGRASP_BACKEND="numba"))
    waiter = _result(procs[0], COMPILE_LIMIT + 120.0)
    explicit_out = _result(explicit, COMPILE_LIMIT + 120.0)
    deadline = time.monotonic() + 60.0
    lock = next(cache.glob("powergrasp-kernels-*.lock"))
    while not backend._lock_free(lock) and time.monotonic() < deadline:  # the warm-up has exited
        time.sleep(0.2)
    after = _result(_start("after", env), 300.0)
    return {"cache": cache, "before": before, "firsts": firsts, "waiter": waiter, "explicit": explicit_out,
            "after": after}


def test_first_call_answers_with_the_numpy_kernels(warmed, numpy_V):
    for r in [*warmed["firsts"], warmed["waiter"]]:
        assert r["backend"] == "numpy" and not r["numba_loaded"], r
        assert r["V"] == pytest.approx(numpy_V, rel=1e-12), r
    print("first optimize() with an empty cache [s]:", [round(r["first_call_s"], 3) for r in warmed["firsts"]])


def test_one_background_compile_writes_the_marker(warmed):
    cache = warmed["cache"]
    assert _starts(cache) == 1, (cache / "powergrasp-warmup.log").read_text()
    ready = list(cache.glob("powergrasp-kernels-*.ready"))
    assert len(ready) == 1 and not list(cache.glob("powergrasp-kernels-*.failed"))
    info = json.loads(ready[0].read_text())
    assert info["uncompiled"] == [], info  # every cached kernel was compiled
    assert "done in" in (cache / "powergrasp-warmup.log").read_text()
    assert list(cache.rglob("*.nbi")), "numba's cache is in the cache folder"


def test_a_later_call_switches_to_numba(warmed, numpy_V):
    r = warmed["waiter"]
    assert r["backend2"] == "numba", r
    assert r["first_kept"] == "numpy" and r["kernels_kept"] == "numpy", r  # a built cost keeps its backend
    assert r["V2"] == pytest.approx(numpy_V, rel=1e-10), r
    print(f"numba in use {r['until_numba_s']:.1f} s after the process started")


def test_a_new_process_uses_numba_from_the_cache(warmed, numpy_V):
    r = warmed["after"]
    assert r["backend"] == "numba" and r["V"] == pytest.approx(numpy_V, rel=1e-10), r
    assert r["cache_misses"] == [], f"compiled in-process, not loaded from the cache: {r['cache_misses']}"
    assert _starts(warmed["cache"]) == 1


def test_explicit_numba_waits_for_the_running_compile(warmed, numpy_V):
    r = warmed["explicit"]
    assert r["backend"] == "numba" and r["V"] == pytest.approx(numpy_V, rel=1e-10), r
    assert r["cache_misses"] == [], f"compiled a second time in-process: {r['cache_misses']}"


def test_nothing_is_written_in_the_package(warmed):
    assert _package_files() == warmed["before"]
    assert not list(PACKAGE.rglob("*.nb[ic]"))


CHECK = r"""
import sys
from powergrasp import backend, load_grasp, optimize
from powergrasp.cost import cost_for
g = load_grasp(sys.argv[1], sys.argv[2]).grasp
started = backend.start_background_compile()
be = backend.resolve_backend()
if be == "numpy":
    optimize(g)
print("RESULT", started, be, "numba" in sys.modules)
"""


@pytest.mark.parametrize("changes, want", [
    ({"POWERGRASP_NO_BACKGROUND_COMPILE": "1"}, "False numba True"),  # auto: numba, compiled in-process as before
    ({"POWERGRASP_BACKEND": "numpy"}, None),
], ids=["opt_out", "numpy"])
def test_opt_out_and_numpy_start_nothing(tmp_path, changes, want):
    cache = tmp_path / "cache"
    env = _env(cache, **changes)
    code = CHECK if want else CHECK.replace("started = backend.start_background_compile()", "started = False")
    p = run_python(code, *FIG6, env=env, timeout=300)
    assert p.code == 0, p.err[-2000:]
    line = [ln for ln in p.out.splitlines() if ln.startswith("RESULT")][-1]
    assert line == f"RESULT {want or 'False numpy False'}", line
    assert not [f for f in cache.rglob("*") if f.is_file()] if cache.exists() else True


def test_bad_opt_out_value_names_the_variable(monkeypatch):
    monkeypatch.setenv("POWERGRASP_NO_BACKGROUND_COMPILE", "maybe\x1b[2J")
    with pytest.raises(InputError) as e:
        backend.background_compile_allowed()
    line = e.value.one_line()
    assert "POWERGRASP_NO_BACKGROUND_COMPILE" in line and "\x1b" not in line
    for v in ("", "0", "no", "OFF"):
        monkeypatch.setenv("POWERGRASP_NO_BACKGROUND_COMPILE", v)
        assert backend.background_compile_allowed()
    monkeypatch.setenv("POWERGRASP_NO_BACKGROUND_COMPILE", " Yes ")
    assert not backend.background_compile_allowed() and not backend.start_background_compile()


def test_marker_key_is_cheap(tmp_path):
    """The key: numba, Python, CPU and the kernels' sources; computed without importing numba."""
    code = ("import sys\nfrom powergrasp import backend\nk = backend.kernel_key()\n"
            "print(k, backend.compiled_kernels_ready(), 'numba' in sys.modules)\n")
    p = run_python(code, env=cli_env(NUMBA_CACHE_DIR=str(tmp_path)))
    key, ready, loaded = p.out.split()
    assert len(key) == 20 and ready == "False" and loaded == "False", p.out
