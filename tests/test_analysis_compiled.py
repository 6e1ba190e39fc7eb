"""The reduced analysis route compiled in one call (``Kernels.reduced_analysis``, numba) against its numpy form
(``powergrasp.analysis._fast_parts`` and ``analyze``'s tail, the reference): every member of the Analysis, eager and
lazily built, every rank decision; where the compiled kernel answers and where it declines (then the numpy form
answers, bit for bit as without kernels).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

import powergrasp.analysis as analysis
from powergrasp.analysis import analyze
from powergrasp.backend import kernels
from powergrasp.grasp import Grasp
from powergrasp.loading import load_grasp

from conftest import CONTACTS, random_grasp

ROOT = Path(__file__).resolve().parents[1]
DATASET = Path(os.environ.get("POWERGRASP_DEXGRASPNET", ROOT.parent / "shared" / "datasets" / "dexgraspnet_shadow"))

ARRAYS = ("E", "G_KR", "E_check", "A", "B", "uncontrollable", "particular_forces", "particular_torques",
          "_equilibrium_map", "wrench_null")
DECISIONS = ("G", "Q", "E", "E_check", "wrench_null")
RTOL = {"E": 1e-9, "E_check": 1e-9, "uncontrollable": 1e-8}  # bases from eigenproblems; the rest 1e-12
SV_RTOL = {"Q": 1e-7}  # Q's singular values come from a Gram matrix (accurate to ~1e-8 s_max); the rest 1e-12


@pytest.fixture(scope="module")
def numba():
    return kernels("numba")


def assert_same_analysis(a, b, what: str) -> None:
    """b (compiled) reports what a (numpy form) reports: integers exactly, arrays and singular values to round-off
    relative to their size."""
    assert (a.rank_G, a.g, a.q, a.h, a.E_agrees) == (b.rank_G, b.g, b.q, b.h, b.E_agrees), what
    for name in ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        if x is None:
            assert y is None, f"{what}: {name}"
            continue
        assert x.shape == y.shape, f"{what}: {name}"
        tol = RTOL.get(name, 1e-12) * max(1.0, float(np.abs(x).max(initial=0.0)))
        np.testing.assert_allclose(y, x, rtol=0, atol=tol, err_msg=f"{what}: {name}")
    for key in DECISIONS:
        da, db = a.decisions[key], b.decisions[key]
        if not hasattr(da, "rank"):  # wrench_null: the basis itself
            np.testing.assert_allclose(db, da, atol=1e-12, err_msg=f"{what}: decisions[{key}]")
            continue
        assert da.rank == db.rank, f"{what}: decisions[{key}].rank"
        sa, sb = da.singular_values, db.singular_values
        assert sa.shape == sb.shape, f"{what}: decisions[{key}] singular values"
        atol = SV_RTOL.get(key, 1e-12) * max(1.0, float(sa.max(initial=0.0)))
        np.testing.assert_allclose(sb, sa, rtol=0, atol=atol, err_msg=f"{what}: decisions[{key}]")
        if np.isfinite(da.gap) and da.gap < 1e6:
            np.testing.assert_allclose(db.gap, da.gap, rtol=1e-6, err_msg=f"{what}: decisions[{key}].gap")
    for name in ("load_residual", "equilibrium_tol"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), f"{what}: {name}"
        if x is not None:
            assert abs(x - y) <= 1e-12 * max(1.0, abs(x)), f"{what}: {name} {x} != {y}"
    assert b._all_loads is None or b._all_loads == a.every_load_in_range(), f"{what}: every_load_in_range"
    assert a.every_load_in_range() == b.every_load_in_range(), f"{what}: every_load_in_range"
    w = a.grasp.load
    if w is not None:
        ea, eb = a.equilibrium(w), b.equilibrium(w)
        assert ea.ok == eb.ok, what


def _answered(grasp: Grasp, numba) -> bool:
    return analysis._compiled_parts(grasp, analysis.DEFAULT_TOL, numba) is not None


def _corpus() -> list[tuple[str, Grasp]]:
    """Random point grasps (3 to 14 contacts, up to 3n - 6 joints), with and without a load, one moved far away."""
    rng = np.random.default_rng(11)
    out = []
    for k in range(12):
        n = int(rng.integers(3, 15))
        g = random_grasp(rng, n=n, m=int(rng.integers(1, 3 * n - 5)))
        out.append((f"random{k} n={g.n} m={g.m}", g))
    g = out[0][1]
    out.append(("no load", g.with_load(None)))
    out.append(("far from the origin", Grasp.from_arrays(g.points + 40.0, g.normals, g.D, g.K, load=g.load)))
    return out


CORPUS = _corpus()


@pytest.mark.parametrize("what,grasp", CORPUS, ids=[w for w, _ in CORPUS])
def test_compiled_route_reports_what_the_numpy_form_reports(what, grasp, numba):
    assert _answered(grasp, numba), f"{what}: the compiled kernel declined a common case"
    got = analyze(grasp, dense=False, kernels=numba)
    assert got._all_loads is not None, what  # found by the kernel, not by Analysis.every_load_in_range
    assert_same_analysis(analyze(grasp, dense=False), got, what)


def test_the_bundled_allegro_power_grasp_is_answered_compiled(numba, monkeypatch):
    grasp = load_grasp("allegro_right_hand", CONTACTS / "allegro_power.yaml").grasp
    ref = analyze(grasp, dense=False)
    dense = analyze(grasp)

    def no_numpy_form(*_a, **_k):
        raise AssertionError("the numpy form answered")

    monkeypatch.setattr(analysis, "_fast_parts", no_numpy_form)
    got = analyze(grasp, dense=False, kernels=numba)
    assert_same_analysis(ref, got, "allegro_power")
    assert (got.h, got.g, got.q) == (dense.h, dense.g, dense.q) == (16, 30, 16)
    np.testing.assert_allclose(got.E, dense.E, atol=1e-9)  # the paper's dense route, oriented alike


def _two_contacts() -> Grasp:
    P = np.array([[0.0, 0, 1], [0, 0, -1]])
    return Grasp.from_arrays(P, -P, np.random.default_rng(1).normal(size=(6, 4)), 1.0, load=np.zeros(6))


def _collinear() -> Grasp:  # rank G = 5: every contact on one line
    P = np.array([[0.0, 0, -1], [0, 0, 0], [0, 0, 1], [0, 0, 2]])
    N = np.array([[1.0, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0]])
    return Grasp.from_arrays(P, N, np.random.default_rng(2).normal(size=(12, 5)), 1.0, load=np.zeros(6))


def _coupled_K() -> Grasp:
    g = random_grasp(np.random.default_rng(3), n=5, m=6)
    K = np.array(g.K, dtype=float)
    K[0, 1] = K[1, 0] = 0.1
    return Grasp.from_arrays(g.points, g.normals, g.D, K, load=g.load)


def _soft() -> Grasp:
    g = random_grasp(np.random.default_rng(4), n=5, m=6)
    return Grasp.from_arrays(g.points, g.normals, np.random.default_rng(5).normal(size=(20, 6)), 1.0, model="soft",
                             mu=0.6, mu_torsion=0.01, load=g.load)


def _many_joints() -> Grasp:  # m > 3n - rank G: Z's Gram by reflectors, which the compiled kernel leaves alone
    return random_grasp(np.random.default_rng(6), n=4, m=9)


DECLINED = [("2 contacts", _two_contacts), ("collinear contacts (rank G = 5)", _collinear),
            ("coupled K", _coupled_K), ("soft contacts", _soft), ("m > 3n - 6", _many_joints)]


@pytest.mark.parametrize("what,make", DECLINED, ids=[w for w, _ in DECLINED])
def test_declined_cases_are_the_numpy_form_bit_for_bit(what, make, numba):
    grasp = make()
    assert not _answered(grasp, numba), what
    a, b = analyze(grasp, dense=False), analyze(grasp, dense=False, kernels=numba)
    assert (a.rank_G, a.g, a.q, a.h) == (b.rank_G, b.g, b.q, b.h)
    for name in ("E", "G_KR", "_equilibrium_map"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), f"{what}: {name}"


def test_the_numpy_backend_declines_and_changes_nothing(fig6):
    assert kernels("numpy").reduced_analysis(fig6.G, fig6.points, fig6.origin, np.diagonal(fig6.K), fig6.D,
                                             np.zeros(6), 1e-9, (0.0,) * 6) is None
    g = random_grasp(np.random.default_rng(8), n=6, m=8)
    a, b = analyze(g, dense=False), analyze(g, dense=False, kernels=kernels("numpy"))
    for name in ("E", "G_KR", "_equilibrium_map", "particular_forces"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_a_planted_error_in_the_compiled_result_is_caught(numba, monkeypatch):
    """The comparison above would see a wrong sign or a wrong column (assert_same_analysis is not vacuous)."""
    g = CORPUS[1][1]
    ref = analyze(g, dense=False)
    real = numba.reduced_analysis

    def flipped(*args):
        out = list(real(*args))
        out[16] = out[16].copy()
        out[16][:, 0] *= -1.0  # E's first column negated: the orientation rule broken
        return tuple(out)

    monkeypatch.setattr(numba, "reduced_analysis", flipped)
    with pytest.raises(AssertionError, match="E"):
        assert_same_analysis(ref, analyze(g, dense=False, kernels=numba), "planted")


@pytest.mark.skipif(not (DATASET / "grasps.jsonl").is_file(), reason=f"the shared dataset is not at {DATASET}")
def test_every_dataset_grasp_agrees_and_most_are_answered_compiled(numba):
    from powergrasp.batch import make_job
    from powergrasp.batch.rows import read_table
    from powergrasp.batch.worker import _spec, context
    from powergrasp.loading import build_grasp

    tab = read_table(DATASET / "grasps.jsonl")
    settings = {"root": "robot0:palm", "defaults": {"mu": 0.5, "f_min": 0.1, "f_max": 10.0},
                "load": {"force": [0, 0, -1]}}
    ctx = context(make_job(DATASET / "hand" / "shadow_hand_dexgraspnet.urdf", settings, folder=tab.folder,
                           source=tab.source, tol=2e-3))
    answered = 0
    for i, row in enumerate(tab.rows):
        grasp = build_grasp(ctx.hand, _spec(ctx, row, i), ctx.part).grasp
        answered += _answered(grasp, numba)
        assert_same_analysis(analyze(grasp, dense=False), analyze(grasp, dense=False, kernels=numba), f"row {i}")
    assert answered >= 0.9 * len(tab.rows), f"{answered} of {len(tab.rows)} rows answered compiled"
