"""Parameters, input validation and the serpenoid posture of snake_model."""

from __future__ import annotations

import math

import numpy as np
import pytest

import snake_model as sm


def test_defaults_are_the_papers_section_4_values():
    p = sm.SnakeParams()
    assert (p.n_links, p.m, p.l, p.J) == (10, 0.68, 0.5, 5.8e-3)
    assert (p.D_xy, p.D_theta, p.D_phi, p.f_max) == (1e-3, 8.4e-3, 0.0, 500.0)
    with pytest.raises(AttributeError):
        p.m = 1.0  # frozen


@pytest.mark.parametrize(
    "field, value, rule",
    [
        ("n_links", 2, "n_links must be >= 3"),
        ("n_links", 4.0, "n_links must be an integer >= 3"),
        ("m", 0.0, "m must be > 0"),
        ("l", -0.5, "l must be > 0"),
        ("J", float("nan"), "J must be finite"),
        ("f_max", 0.0, "f_max must be > 0"),
        ("D_xy", -1e-3, "D_xy must be >= 0"),
        ("D_theta", "x", "D_theta must be a number"),
        ("D_phi", float("inf"), "D_phi must be finite"),
    ],
)
def test_bad_parameter_names_field_and_value(field, value, rule):
    with pytest.raises(sm.ParameterError, match=rule) as info:
        sm.SnakeParams(**{field: value})
    assert repr(value) in str(info.value)


def test_load_params_from_yaml(tmp_path):
    f = tmp_path / "robot.yaml"
    f.write_text("robot:\n  n_links: 4\n  m: 1.0\n  f_max: 200\n")
    p = sm.load_params(f)
    assert p.n_links == 4 and p.m == 1.0 and p.f_max == 200.0 and p.l == 0.5
    f.write_text("robot:\n  n_link: 4\n")
    with pytest.raises(sm.ParameterError, match=r"unknown key\(s\) \['n_link'\] in robot"):
        sm.load_params(f)
    with pytest.raises(sm.ParameterError, match="cannot read"):
        sm.load_params(tmp_path / "missing.yaml")


def test_shipped_robot_yaml_loads_to_the_defaults():
    from pathlib import Path

    cfg = Path(__file__).resolve().parents[1] / "config" / "robot.yaml"
    assert sm.load_params(cfg) == sm.SnakeParams()


@pytest.mark.parametrize(
    "call",
    [
        lambda p: sm.forward_dynamics(p, np.zeros(9), np.zeros(2), np.zeros(9)),
        lambda p: sm.forward_dynamics(p, np.zeros(10), np.zeros(3), np.zeros(9)),
        lambda p: sm.side_forces(p, np.zeros(10), np.zeros(2), np.zeros(10)),
        lambda p: sm.inverse_dynamics(p, np.zeros(10), np.zeros(2), np.zeros(3)),
        lambda p: sm.manipulability(p, np.zeros((10, 1)), np.zeros(2)),
    ],
)
def test_wrong_shapes_raise_state_error(call):
    with pytest.raises(sm.StateError, match="must have shape"):
        call(sm.SnakeParams())


def test_nan_input_raises_state_error_naming_the_array():
    p = sm.SnakeParams()
    theta = np.zeros(10)
    theta[3] = np.nan
    with pytest.raises(sm.StateError, match="theta holds NaN"):
        sm.forward_dynamics(p, theta, np.zeros(2), np.zeros(9))
    with pytest.raises(sm.StateError, match="tau holds NaN or inf"):
        sm.side_forces(p, np.zeros(10), np.zeros(2), np.full(9, np.inf))


def test_unknown_measure_and_bad_rcond():
    p = sm.SnakeParams()
    with pytest.raises(sm.ParameterError, match="measure must be one of"):
        sm.manipulability(p, np.zeros(10), np.zeros(2), "volume")
    with pytest.raises(sm.ParameterError, match="rcond must be in"):
        sm.inverse_dynamics(p, np.zeros(10), np.zeros(2), np.zeros(2), rcond=-1.0)


def test_serpenoid_angles_follow_eq_21():
    phi = sm.serpenoid_angles(10, 0.5, 1.0, 0.3)
    assert phi.shape == (9,)
    i = np.arange(1, 10)
    np.testing.assert_allclose(phi, 0.5 * np.sin(0.3 + 2 * math.pi * 1.0 * (i - 1) / 10))
    theta = sm.serpenoid_theta(10, 0.5, 1.0, 0.3, heading_rad=0.2)
    np.testing.assert_allclose(np.diff(theta), phi)
    assert abs(theta.mean() - 0.2) < 1e-12
    with pytest.raises(sm.ParameterError, match="n_links"):
        sm.serpenoid_angles(2, 0.5, 1.0, 0.0)


def test_positions_match_the_convention():
    """p_i = r - 2 l sum_{k<i} e_k - l e_i; joints 2 l apart; wheel 1 l behind the head."""
    p = sm.SnakeParams(n_links=4)
    theta = np.array([0.0, 0.5, -0.3, 0.2])
    r = np.array([1.0, 2.0])
    P = sm.wheel_positions(p, theta, r)
    Jp = sm.joint_positions(p, theta, r)
    np.testing.assert_allclose(P[0], r - 0.5 * np.array([1.0, 0.0]))
    np.testing.assert_allclose(np.linalg.norm(np.diff(Jp, axis=0), axis=1), 1.0)
    np.testing.assert_allclose(P, 0.5 * (Jp[:-1] + Jp[1:]))
