"""The manipulability maps of Figs. 3-6 (snake_model.maps) and the snake-maps command
(snake_study.maps_cli)."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from snake_model import ParameterError, SnakeParams, joint_positions, manipulability
from snake_model import serpenoid_theta as serpenoid_theta_ref
from snake_model.maps import (
    CSV_COLUMNS,
    compute_map,
    evaluate_map,
    peak_T,
    phase_aggregate,
    phase_values,
    self_crossing,
    serpenoid_theta_grid,
)
from snake_study.maps_cli import main

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _read_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float)


def test_cli_small_grid_writes_csv_and_pngs(tmp_path, capsys):
    out = tmp_path / "maps"
    rc = main(["--out", str(out), "--links", "4", "10", "--a-steps", "3", "--T-steps", "4",
               "--phases", "2", "--a-max", "1.0", "--T-max", "2.5"])
    assert rc == 0
    header, data = _read_csv(out / "maps.csv")
    assert tuple(header) == CSV_COLUMNS
    assert data.shape == (2 * 3 * 4 * 2, 6)
    assert np.isfinite(data).all() and (data[:, 4:] >= 0).all()
    assert sorted(set(data[:, 0])) == [4.0, 10.0]
    np.testing.assert_allclose(sorted(set(data[:, 1])), np.linspace(0.05, 1.0, 3))
    np.testing.assert_allclose(sorted(set(data[:, 2])), np.linspace(0.1, 2.5, 4))
    np.testing.assert_allclose(sorted(set(data[:, 3])), [0.0, math.pi])
    # sigma2 is > 0 somewhere for both measures (a real map, not zeros).
    assert (data[:, 4] > 1e-6).any() and (data[:, 5] > 1e-6).any()
    names = ["maps.png", "maps_normalised.png"] + [
        f"map_{n}links_{m}.png" for n in (4, 10) for m in ("ordinary", "proposed")]
    for name in names:
        blob = (out / name).read_bytes()
        assert len(blob) > 1000 and blob.startswith(PNG_MAGIC), name
    printed = capsys.readouterr()
    assert "[4 links, ordinary]" in printed.out and "[10 links, proposed]" in printed.out
    assert "grid max sigma2" in printed.out
    assert "[snake-maps]" in printed.err  # progress line


def test_cli_csv_values_equal_compute_map_and_config_is_used(tmp_path):
    cfg = tmp_path / "robot.yaml"
    cfg.write_text("robot:\n  n_links: 7\n  m: 1.3\n  J: 0.02\n")
    out = tmp_path / "o"
    rc = main(["--out", str(out), "--links", "5", "--a-steps", "2", "--T-steps", "3",
               "--phases", "3", "--config", str(cfg), "--no-plots", "--speed", "0.8"])
    assert rc == 0
    assert not (out / "maps.png").exists()
    _, data = _read_csv(out / "maps.csv")
    params = SnakeParams(n_links=5, m=1.3, J=0.02)
    a, T, w = np.linspace(0.05, 1.5, 2), np.linspace(0.1, 3.0, 3), phase_values(3)
    for col, measure in ((4, "ordinary"), (5, "proposed")):
        expect = compute_map(params, a, T, w, measure, 0.8)
        np.testing.assert_allclose(data[:, col], expect.ravel(), rtol=1e-9)
    # The default robot gives different numbers: the file really was read.
    default = compute_map(SnakeParams(n_links=5), a, T, w, "ordinary", 0.8)
    assert not np.allclose(data[:, 4], default.ravel(), rtol=1e-3)


def test_theta_grid_matches_serpenoid_theta(rng):
    a = rng.uniform(0.0, 1.5, 3)
    T = rng.uniform(0.0, 4.0, 4)
    w = rng.uniform(0.0, 2 * math.pi, 2)
    grid = serpenoid_theta_grid(6, a, T, w)
    assert grid.shape == (3, 4, 2, 6)
    for i, j, k in np.ndindex(3, 4, 2):
        np.testing.assert_allclose(grid[i, j, k], serpenoid_theta_ref(6, a[i], T[j], w[k]),
                                   rtol=0, atol=1e-14)


@pytest.mark.parametrize("n_links", [4, 10])
@pytest.mark.parametrize("measure", ["ordinary", "proposed"])
def test_compute_map_equals_manipulability(rng, n_links, measure):
    params = SnakeParams(n_links=n_links)
    a = np.linspace(0.1, 1.4, 5)
    T = np.linspace(0.2, 2.9, 6)
    w = phase_values(3)
    speed = 0.35
    S = compute_map(params, a, T, w, measure, speed)
    assert S.shape == (5, 6, 3)
    for _ in range(8):
        i, j, k = rng.integers(5), rng.integers(6), rng.integers(3)
        theta = serpenoid_theta_ref(n_links, a[i], T[j], w[k])
        r_dot = speed * np.array([math.cos(theta[0]), math.sin(theta[0])])  # along e_1
        _, s2 = manipulability(params, theta, r_dot, measure)
        assert S[i, j, k] == pytest.approx(s2, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("measure", ["ordinary", "proposed"])
def test_sigma2_is_zero_for_the_straight_posture(measure):
    params = SnakeParams(n_links=10)
    T = np.linspace(0.1, 3.0, 5)
    w = phase_values(4)
    S = compute_map(params, np.array([0.0, 0.5]), T, w, measure)
    scale = S[1].max()
    assert scale > 0
    assert np.abs(S[0]).max() <= 1e-9 * scale
    assert (S[1] > 1e-6 * scale).all()


def test_speed_enters_only_the_proposed_measure():
    params = SnakeParams(n_links=6)
    a, T, w = np.array([0.4, 0.9]), np.array([0.8, 1.7]), phase_values(3)
    o0 = compute_map(params, a, T, w, "ordinary", 0.0)
    o1 = compute_map(params, a, T, w, "ordinary", 3.0)
    p0 = compute_map(params, a, T, w, "proposed", 0.0)
    p1 = compute_map(params, a, T, w, "proposed", 3.0)
    np.testing.assert_array_equal(o0, o1)
    assert np.abs(p1 / p0 - 1).max() > 1e-6


def test_mirror_and_period_symmetries():
    """omega t + pi is the mirror posture; phase means at T and n - T coincide."""
    n = 4
    params = SnakeParams(n_links=n)
    a = np.array([0.3, 1.1])
    T = np.array([0.7, 1.3])
    w = phase_values(6)  # closed under omega t -> -omega t and omega t -> omega t + pi
    for measure in ("ordinary", "proposed"):
        S = compute_map(params, a, T, w, measure)
        np.testing.assert_allclose(S[..., :3], S[..., 3:], rtol=1e-8)
        S_mirror = compute_map(params, a, n - T, w, measure)
        np.testing.assert_allclose(phase_aggregate(S), phase_aggregate(S_mirror), rtol=1e-8)


def test_phase_aggregate():
    v = np.array([[[1.0, 2.0, 9.0]]])
    assert phase_aggregate(v)[0, 0] == pytest.approx(4.0)
    assert phase_aggregate(v, "median")[0, 0] == pytest.approx(2.0)
    with pytest.raises(ParameterError, match="'max'"):
        phase_aggregate(v, "max")
    with pytest.raises(ParameterError, match=r"\(1, 3\)"):
        phase_aggregate(v[0])


def test_peak_T_on_a_known_map():
    a = np.linspace(0.2, 1.0, 5)
    T = np.linspace(0.0, 3.0, 31)
    T_star = 0.9 + 0.5 * a  # best period grows with amplitude: 1.0 .. 1.4, on the grid
    S = a[:, None] ** 2 * np.exp(-((T[None, :] - T_star[:, None]) ** 2))
    pk = peak_T(S, a, T)
    assert pk.a_best == pytest.approx(1.0)
    assert pk.T_best == pytest.approx(1.4)
    np.testing.assert_allclose(pk.T_per_a, T_star, atol=1e-12)
    assert pk.T_profile == pytest.approx(1.2)  # equal weight per a: the middle of 1.0 .. 1.4
    # Restricting the search moves the peak into the allowed region.
    valid = np.broadcast_to(T[None, :] <= 1.0, S.shape)
    pk2 = peak_T(S, a, T, valid=valid)
    assert pk2.T_best <= 1.0 and np.nanmax(pk2.T_per_a) <= 1.0
    with pytest.raises(ParameterError, match="shape"):
        peak_T(S[:, :-1], a, T)
    with pytest.raises(ParameterError, match="no valid"):
        peak_T(S, a, T, valid=np.zeros_like(S, dtype=bool))


def _crosses_brute(P):
    def ccw(o, p, q):
        return (p[0] - o[0]) * (q[1] - o[1]) - (p[1] - o[1]) * (q[0] - o[0])

    n = len(P) - 1
    for i in range(n):
        for j in range(i + 2, n):
            A, B, C, D = P[i], P[i + 1], P[j], P[j + 1]
            if ccw(C, D, A) * ccw(C, D, B) < 0 and ccw(A, B, C) * ccw(A, B, D) < 0:
                return True
    return False


def test_self_crossing_against_joint_positions():
    n = 10
    params = SnakeParams(n_links=n)
    a = np.array([0.0, 0.4, 1.0, 1.5])
    T = np.array([0.3, 0.6, 1.0, 2.0])
    w = phase_values(3)
    got = self_crossing(n, a, T, w)
    expect = np.zeros_like(got)
    for i, j, k in np.ndindex(*got.shape):
        theta = serpenoid_theta_ref(n, a[i], T[j], w[k])
        expect[i, j, k] = _crosses_brute(joint_positions(params, theta, np.zeros(2)))
    np.testing.assert_array_equal(got, expect)
    assert not got[0].any()  # straight body
    assert got[3].any()  # a = 1.5 rad coils the 10-link body


def test_evaluate_map_errors():
    p = SnakeParams(n_links=4)
    with pytest.raises(ParameterError, match="'best'"):
        evaluate_map(p, [0.1], [1.0], [0.0], "best")
    with pytest.raises(ParameterError, match="a_values must be >= 0"):
        evaluate_map(p, [-0.1, 0.2], [1.0], [0.0], "ordinary")
    with pytest.raises(ParameterError, match="speed_mps"):
        evaluate_map(p, [0.1], [1.0], [0.0], "proposed", float("nan"))
    with pytest.raises(ParameterError, match="T_values"):
        evaluate_map(p, [0.1], [], [0.0], "proposed")
    with pytest.raises(ParameterError, match="phases"):
        phase_values(0)


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--a-min", "1.2", "--a-max", "0.5"], "1.2"),
        (["--a-min", "-0.3"], "-0.3"),
        (["--T-min", "2.5", "--T-max", "2.5"], "2.5"),
        (["--a-steps", "1"], "'1'"),
        (["--T-steps", "ten"], "'ten'"),
        (["--phases", "0"], "'0'"),
        (["--speed", "-1"], "-1"),
        (["--speed", "nan"], "'nan'"),
        (["--links", "2"], "'2'"),
        (["--links", "4", "4"], "[4]"),
        (["--aggregate", "max"], "'max'"),
    ],
)
def test_bad_arguments_exit_with_a_message(tmp_path, capsys, args, needle):
    with pytest.raises(SystemExit) as exc:
        main(["--out", str(tmp_path / "x"), "--no-plots", *args])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert needle in err, err
    assert not (tmp_path / "x" / "maps.csv").exists()


def test_bad_config_file_exits_with_its_name(tmp_path, capsys):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("robot:\n  m: -1.0\n")
    with pytest.raises(SystemExit):
        main(["--out", str(tmp_path / "x"), "--no-plots", "--config", str(cfg)])
    err = capsys.readouterr().err
    assert "m must be > 0" in err and "-1.0" in err
