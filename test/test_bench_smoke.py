"""Smoke test of bench/bench_model.py: its states, its agreement check, a tiny run.

No timing is asserted: the test checks that the benchmark times what it claims
(fast, kernel and dense paths giving the same numbers on the states it times)
and that a quick run writes complete JSON and Markdown reports.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

import snake_model as sm

BENCH = Path(__file__).resolve().parents[1] / "bench" / "bench_model.py"


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("bench_model", BENCH)
    module = importlib.util.module_from_spec(spec)
    sys.modules["bench_model"] = module  # dataclasses look their module up here
    try:
        spec.loader.exec_module(module)
        yield module
    finally:
        sys.modules.pop("bench_model", None)


def test_states_are_seeded_serpenoid_postures(bench):
    a = bench.make_states(10, 4, seed=7)
    b = bench.make_states(10, 4, seed=7)
    c = bench.make_states(10, 4, seed=8)
    for sa, sb in zip(a, b, strict=True):
        np.testing.assert_array_equal(sa.theta, sb.theta)
        np.testing.assert_array_equal(sa.r_dot, sb.r_dot)
        np.testing.assert_array_equal(sa.tau, sb.tau)
    assert not np.allclose(a[0].theta, c[0].theta)
    for st in a:
        assert st.theta.shape == (10,) and st.r_dot.shape == (2,) and st.tau.shape == (9,)
        # serpenoid joint angles, amplitude capped at 1.2 rad
        phi = np.diff(st.theta)
        assert 0.0 < np.max(np.abs(phi)) <= 1.2 + 1e-12
        speed = np.linalg.norm(st.r_dot)
        assert 0.1 <= speed <= 0.5
        # the head moves forward, roughly along its link
        assert st.r_dot @ np.array([np.cos(st.theta[0]), np.sin(st.theta[0])]) > 0.5 * speed


@pytest.mark.parametrize("n", [4, 10, 30])
def test_fast_kernel_and_dense_agree_on_the_timed_states(bench, n):
    params = sm.SnakeParams(n_links=n)
    states = bench.make_states(n, 3)
    for name, op in bench.OPS.items():
        errors = bench.agreement_errors(op, params, states)
        assert set(errors) == {f"{kind}/{g}" for kind in ("kernel", "dense")
                               for g in op.group_names}, name
        for key, err in errors.items():
            assert err <= bench.tolerance(name, key.split("/")[1]), (name, key, err)


def test_agreement_check_catches_a_wrong_fast_result(bench):
    """A fast path 0.1 % off must show up as a relative error of 1e-3 (not vacuous)."""
    params = sm.SnakeParams(n_links=10)
    states = bench.make_states(10, 2)
    op = bench.OPS["sf"]

    def wrong_side_forces(p, theta, r_dot, tau):
        return 1.001 * sm.side_forces(p, theta, r_dot, tau)

    bad = dataclasses.replace(op, fast_call=lambda p, st: (wrong_side_forces,
                                                           (p, st.theta, st.r_dot, st.tau)))
    errors = bench.agreement_errors(bad, params, states)
    assert errors["dense/f"] == pytest.approx(1e-3, rel=1e-6)
    assert errors["kernel/f"] == pytest.approx(1e-3 / 1.001, rel=1e-6)


def test_run_fails_when_fast_and_dense_disagree(bench, monkeypatch, tmp_path, capsys):
    op = bench.OPS["fd"]

    def wrong_fd(p, theta, r_dot, tau):
        return sm.forward_dynamics(p, theta, r_dot, tau) + 1e-3

    monkeypatch.setattr(bench, "OPS", {"fd": dataclasses.replace(
        op, fast_call=lambda p, st: (wrong_fd, (p, st.theta, st.r_dot, st.tau)))})
    monkeypatch.setattr(bench, "measure_jit", lambda cold: {"error": "skipped in test"})
    rc = bench.main(["--quick", "--sizes", "4", "--json", str(tmp_path / "b.json")])
    assert rc == 1
    assert "fast and dense disagree at n=4 fd" in capsys.readouterr().err
    report = json.loads((tmp_path / "b.json").read_text())
    assert [r["agree"] for r in report["results"]] == [False]


def test_quick_run_writes_json_and_markdown(bench, tmp_path, capsys):
    out_json, out_md = tmp_path / "bench.json", tmp_path / "bench.md"
    rc = bench.main(["--quick", "--sizes", "4", "10", "--json", str(out_json),
                     "--markdown", str(out_md)])
    assert rc == 0
    report = json.loads(out_json.read_text())
    got = {(r["n"], r["op"]) for r in report["results"]}
    assert got == {(n, op) for n in (4, 10) for op in bench.OPS}
    for r in report["results"]:
        assert r["agree"], r
        assert r["dense_states_checked"] >= 1
        assert r["rounds"] >= 3 and r["fast_blocks"] >= r["rounds"]
        for path in ("fast_us", "kernel_us", "dense_us"):
            assert 0.0 < r[path]["median"] <= r[path]["p90"]
        assert r["ratio_dense_fast"] == pytest.approx(
            r["dense_us"]["median"] / r["fast_us"]["median"])
    status = {t["name"]: t["status"] for t in report["targets"]}
    assert len(status) == 5
    assert status["combined call at n=10: dense/fast >= 10"] in ("PASS", "FAIL")
    # growth targets need n = 30 and n = 300, which a smoke run does not time
    assert [s for name, s in status.items() if "growth" in name] == ["SKIP"] * 3
    env = report["environment"]
    assert env["OPENBLAS_NUM_THREADS"] and env["threadpoolctl"]
    assert "first_call_ms" in report["jit"]["cached"] or "error" in report["jit"]["cached"]
    md = out_md.read_text()
    assert "| n | operation | fast us (p90) |" in md
    assert md.count("\n| 10 | ") == len(bench.OPS)
    text = capsys.readouterr().out
    assert "validate their inputs" in text
    assert "PASS" in text or "FAIL" in text


def test_bad_sizes_are_rejected(bench, capsys):
    with pytest.raises(SystemExit):
        bench.main(["--sizes", "2"])
    assert "n >= 3" in capsys.readouterr().err
