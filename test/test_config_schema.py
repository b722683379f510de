"""The shipped ROS parameter file against the nodes' declared schemas, and against the cores."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

import snake_model as sm
from snake_controller.core import ControllerConfig, load_controller_config
from snake_controller.manipulability_node import manipulability_schema
from snake_controller.node import config_from_values, controller_schema
from snake_msgs_py.params import ParameterValueError, schema_defaults
from snake_msgs_py.recorder import recorder_config_schema
from snake_sim.core import load_sim_config
from snake_sim.node import simulator_schema

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config"
SCHEMAS = {
    "simulator": simulator_schema,
    "controller": controller_schema,
    "manipulability": manipulability_schema,
    "recorder": recorder_config_schema,
}


def _flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


@pytest.fixture(scope="module")
def ros_yaml() -> dict:
    return yaml.safe_load((CONFIG / "snake.yaml").read_text())


@pytest.mark.parametrize("node", sorted(SCHEMAS))
def test_every_yaml_value_is_declared_and_valid(ros_yaml, node):
    specs = {s.name: s for s in SCHEMAS[node]()}
    values = _flatten(ros_yaml["/**"]["ros__parameters"])
    values.update(_flatten(ros_yaml[node]["ros__parameters"]))
    unknown = sorted(set(values) - set(specs))
    assert not unknown, f"{node}: parameters in snake.yaml that the node does not declare"
    for name, value in values.items():
        spec = specs[name]
        assert spec.check(value) == spec.check(spec.default), (
            f"{node}.{name}: snake.yaml has {value!r}, the declared default is {spec.default!r}"
        )
    missing = sorted(set(specs) - set(values))
    assert not missing, f"{node}: declared parameters missing from snake.yaml: {missing}"


def test_yaml_names_only_known_nodes(ros_yaml):
    assert set(ros_yaml) == {"/**", *SCHEMAS}


def test_robot_section_equals_the_model_defaults_and_robot_yaml(ros_yaml):
    robot = ros_yaml["/**"]["ros__parameters"]["robot"]
    assert sm.SnakeParams(**robot) == sm.SnakeParams() == sm.load_params(CONFIG / "robot.yaml")


def test_node_defaults_equal_the_core_defaults():
    sim_defaults = schema_defaults(simulator_schema())
    cfg = load_sim_config(CONFIG / "sim.yaml")
    assert sim_defaults["dt_s"] == cfg.dt_s
    assert sim_defaults["control_period_s"] == cfg.control_period_s
    assert tuple(sim_defaults["initial.head_velocity_mps"]) == cfg.initial.head_velocity_mps
    ctl = config_from_values(schema_defaults(controller_schema()))
    shipped = load_controller_config(CONFIG / "controller.yaml")
    assert ctl == ControllerConfig().replace(path=ctl.path) == shipped.replace(path=ctl.path)


@pytest.mark.parametrize(
    "schema, name, value, rule",
    [
        (simulator_schema, "dt_s", 0.0, "must be > 0"),
        (simulator_schema, "mode", "fast", "must be one of"),
        (controller_schema, "kind", "pid", "must be one of"),
        (controller_schema, "n_directions", 0, "must be >= 1"),
        (manipulability_schema, "robot.m", -1.0, "must be > 0"),
        (controller_schema, "v_mps", float("nan"), "must be finite"),
    ],
)
def test_schema_rejects_bad_values_naming_them(schema, name, value, rule):
    spec = {s.name: s for s in schema()}[name]
    with pytest.raises(ParameterValueError, match=rule) as info:
        spec.check(value)
    assert name in str(info.value)
