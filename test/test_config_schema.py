"""The shipped configuration files against the declared schemas they are generated from.

config/robot.yaml, sim.yaml, controller.yaml, snake.yaml and the parameter tables of
docs/ros.md are written by scripts/gen_config.py from the configuration dataclasses; here the
shipped text must equal what the schema generates, every value must load through
``from_mapping`` (the core files) or the ROS declaration path (``snake.yaml``), and the
declared rules must reject bad values naming them.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
from pathlib import Path

import pytest
import yaml

import snake_model as sm
from snake_controller.config import ControllerConfig, SerpenoidConfig, load_controller_config
from snake_controller.errors import ControllerConfigError
from snake_controller.manipulability_node import manipulability_schema
from snake_controller.node import controller_schema
from snake_controller.node_config import ControllerNodeConfig, ManipulabilityNodeConfig
from snake_model import schema as sc
from snake_node_kit.params import (
    NODE_SECTION,
    ParameterValueError,
    ParamSpec,
    parameter_values,
    schema_defaults,
)
from snake_sim.core import InitialCondition, SimConfig, SimConfigError, load_sim_config
from snake_sim.node import simulator_schema
from snake_sim.node_config import SimulatorNodeConfig
from snake_tools.foxglove_bridge import foxglove_schema
from snake_tools.foxglove_config import FoxgloveNodeConfig
from snake_tools.recorder import recorder_config_schema
from snake_tools.recorder_config import RecorderNodeConfig

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config"
SCHEMAS = {
    "simulator": simulator_schema,
    "controller": controller_schema,
    "manipulability": manipulability_schema,
    "recorder": recorder_config_schema,
    "foxglove": foxglove_schema,
}
NODE_CONFIGS = {
    "simulator": SimulatorNodeConfig,
    "controller": ControllerNodeConfig,
    "manipulability": ManipulabilityNodeConfig,
    "recorder": RecorderNodeConfig,
    "foxglove": FoxgloveNodeConfig,
}


def _load_generator():
    spec = importlib.util.spec_from_file_location("gen_config", ROOT / "scripts" / "gen_config.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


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


# ------------------------------------------------------------------ generated text


@pytest.fixture(scope="module")
def generated() -> dict:
    return _load_generator().render(ROOT)


@pytest.mark.parametrize("name", ["config/robot.yaml", "config/sim.yaml",
                                  "config/controller.yaml", "config/snake.yaml", "docs/ros.md"])
def test_shipped_file_is_what_the_schema_generates(generated, name):
    path = ROOT / name
    assert path in generated
    assert path.read_text() == generated[path], (
        f"{name} differs from the schema: run scripts/gen_config.py"
    )


def test_generated_headers_say_how_they_are_generated(generated):
    for path, text in generated.items():
        if path.suffix == ".yaml":
            header = []
            for line in text.splitlines():
                if not line.startswith("#"):
                    break
                header.append(line)
            assert "generated" in " ".join(header).lower(), path
            assert "scripts/gen_config.py" in " ".join(header), path


def test_installed_share_config_is_the_source_tree_copy():
    assert (ROOT / "src" / "snake_bringup" / "config").resolve() == CONFIG.resolve()


# ------------------------------------------------------------------ values load


def test_core_files_load_to_the_defaults_through_from_mapping():
    assert sm.load_params(CONFIG / "robot.yaml") == sm.SnakeParams()
    assert load_sim_config(CONFIG / "sim.yaml") == SimConfig()
    assert load_controller_config(CONFIG / "controller.yaml") == ControllerConfig()
    for cls, name in ((sm.SnakeParams, "robot"), (SimConfig, "sim"),
                      (ControllerConfig, "controller")):
        data = yaml.safe_load((CONFIG / f"{name}.yaml").read_text())[name]
        assert sc.from_mapping(cls, data) == cls()
        assert sc.to_mapping(cls()) == data  # every declared field is in the file


@pytest.mark.parametrize("node", sorted(SCHEMAS))
def test_every_yaml_value_is_declared_and_valid(ros_yaml, node):
    specs = {s.name: s for s in SCHEMAS[node]()}
    values = _flatten(ros_yaml["/**"]["ros__parameters"])
    values.update(_flatten(ros_yaml[NODE_SECTION.format(node)]["ros__parameters"]))
    unknown = sorted(set(values) - set(specs))
    assert not unknown, f"{node}: parameters in snake.yaml that the node does not declare"
    for name, value in values.items():
        spec = specs[name]
        assert spec.check(value) == spec.check(spec.default), (
            f"{node}.{name}: snake.yaml has {value!r}, the declared default is {spec.default!r}"
        )
    missing = sorted(set(specs) - set(values))
    assert not missing, f"{node}: declared parameters missing from snake.yaml: {missing}"


@pytest.mark.parametrize("node", sorted(NODE_CONFIGS))
def test_yaml_values_build_the_node_config_through_the_declaration_path(ros_yaml, node):
    """The values of snake.yaml, checked as rclpy would hand them over, give the defaults."""
    cls = NODE_CONFIGS[node]
    specs = {s.name: s for s in SCHEMAS[node]()}
    values = _flatten(ros_yaml["/**"]["ros__parameters"])
    values.update(_flatten(ros_yaml[NODE_SECTION.format(node)]["ros__parameters"]))
    checked = {name: specs[name].check(value) for name, value in values.items()}
    cfg = sc.from_flat(cls, checked)
    assert cfg == cls()
    assert {k: v for k, v in parameter_values(cfg).items() if k in checked} == checked


def test_yaml_names_only_known_nodes(ros_yaml):
    assert set(ros_yaml) == {"/**", *(NODE_SECTION.format(n) for n in SCHEMAS)}


def test_robot_section_equals_the_model_defaults_and_robot_yaml(ros_yaml):
    robot = ros_yaml["/**"]["ros__parameters"]["robot"]
    assert sm.SnakeParams(**robot) == sm.SnakeParams() == sm.load_params(CONFIG / "robot.yaml")


def test_node_defaults_equal_the_core_defaults():
    sim_defaults = schema_defaults(simulator_schema())
    cfg = load_sim_config(CONFIG / "sim.yaml")
    assert sim_defaults["dt_s"] == cfg.dt_s
    assert sim_defaults["control_period_s"] == cfg.control_period_s
    assert tuple(sim_defaults["initial.head_velocity_mps"]) == cfg.initial.head_velocity_mps
    assert SimulatorNodeConfig().sim == cfg
    ctl = sc.from_flat(ControllerNodeConfig, schema_defaults(controller_schema())).controller
    shipped = load_controller_config(CONFIG / "controller.yaml")
    assert ctl == ControllerConfig() == shipped
    manip = sc.from_flat(ManipulabilityNodeConfig, schema_defaults(manipulability_schema()))
    assert manip.search == ControllerConfig()


def test_ros_spelling_of_none_maps_to_none_and_back():
    specs = {s.name: s for s in controller_schema()}
    assert specs["tau_max_Nm"].default == 0.0
    assert specs["tau_max_Nm"].check(0.0) == 0.0  # the spelling is accepted despite "> 0"
    cfg = sc.from_flat(ControllerNodeConfig, {"tau_max_Nm": 0.0})
    assert cfg.controller.tau_max_Nm is None
    cfg = sc.from_flat(ControllerNodeConfig, {"tau_max_Nm": 2.5})
    assert cfg.controller.tau_max_Nm == 2.5
    assert parameter_values(cfg)["tau_max_Nm"] == 2.5
    sim = sc.from_flat(SimulatorNodeConfig, {"initial.phi_rad": [0.0]})
    assert sim.sim.initial.phi_rad is None
    sim = sc.from_flat(SimulatorNodeConfig, {"initial.phi_rad": [0.1] * 9})
    assert sim.sim.initial.phi_rad == (0.1,) * 9


def test_controller_kind_selects_the_measure():
    assert sc.from_flat(ControllerNodeConfig, {"kind": "ordinary"}).controller.measure \
        == "ordinary"
    assert sc.from_flat(ControllerNodeConfig, {"kind": "serpenoid"}).controller.measure \
        == ControllerConfig().measure
    assert sc.from_flat(ManipulabilityNodeConfig, {"measure": "ordinary"}).search.measure \
        == "ordinary"


def test_core_fields_a_node_does_not_use_are_not_its_parameters():
    ctl = {s.name for s in controller_schema()}
    assert not ctl & {"measure", "control_rate_hz", "path.kind", "path.points"}
    sim = {s.name for s in simulator_schema()}
    assert not sim & {"initial.theta_rad", "initial.serpenoid_a_rad"}
    assert "output" not in {s.name for s in recorder_config_schema()}


def test_descriptors_carry_unit_range_and_read_only():
    specs = {s.name: s for s in simulator_schema()}
    d = specs["dt_s"].descriptor()
    assert d.read_only and "[s]" in d.description and d.additional_constraints == "> 0, <= 1"
    # the open end (> 0) is left to the field's rule; an inclusive range cannot hold it
    assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == \
        (-1e300, 1.0)
    d = specs["start_joint_states_subscribers"].descriptor()  # an integer: >= 0, <= 1000
    assert (d.integer_range[0].from_value, d.integer_range[0].to_value) == (0, 1000)
    d = specs["initial.heading_rad"].descriptor()  # closed at both ends: the range says it
    assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == \
        (-10.0, 10.0)
    d = specs["mode"].descriptor()
    assert "lockstep, free_running" in d.description
    d = {s.name: s for s in controller_schema()}["tau_max_Nm"].descriptor()
    assert "0.0 = no limit" in d.description
    assert d.floating_point_range[0].from_value == 0.0  # the None spelling is in range


# ------------------------------------------------------------------ bad values


@pytest.mark.parametrize(
    "schema, name, value, rule",
    [
        (simulator_schema, "dt_s", 0.0, "must be > 0"),
        (simulator_schema, "mode", "fast", "must be one of"),
        (controller_schema, "kind", "pid", "must be one of"),
        (controller_schema, "n_directions", 0, "must be >= 2"),
        (manipulability_schema, "robot.m", -1.0, "must be > 0"),
        (controller_schema, "v_mps", float("nan"), "must be finite"),
        (controller_schema, "tau_max_Nm", -1.0, "must be > 0"),
        (simulator_schema, "initial.head_xy_m", [1.0], "must have 2 entries"),
    ],
)
def test_schema_rejects_bad_values_naming_them(schema, name, value, rule):
    spec = {s.name: s for s in schema()}[name]
    with pytest.raises(ParameterValueError, match=rule) as info:
        spec.check(value)
    assert name in str(info.value) and repr(value) in str(info.value)


@pytest.mark.parametrize(
    "cls, data, error, match",
    [
        (sm.SnakeParams, {"n_link": 4}, sm.ParameterError, r"unknown key\(s\) \['n_link'\]"),
        (SimConfig, {"initial": {"speed": 1.0}}, SimConfigError,
         r"unknown key\(s\) \['speed'\] in sim\.initial"),
        (ControllerConfig, {"path": {"kind": "spline"}}, ControllerConfigError,
         r"controller\.path\.kind must be one of"),
        (SimulatorNodeConfig, {"mode": "fast"}, SimConfigError, r"simulator\.mode must be one"),
        (RecorderNodeConfig, {"topics": []}, ValueError, r"recorder\.topics must have at least 1"),
    ],
)
def test_from_mapping_rejects_bad_data_naming_it(cls, data, error, match):
    with pytest.raises(error, match=match):
        sc.from_mapping(cls, data)


def test_unknown_keys_list_the_known_ones():
    with pytest.raises(ControllerConfigError, match=r"known: \['a_rad', 'T_waves'"):
        sc.from_mapping(SerpenoidConfig, {"freq": 1.0})
    with pytest.raises(SimConfigError, match=r"unknown parameter\(s\) \['dt'\]"):
        sc.from_flat(SimulatorNodeConfig, {"dt": 0.001})


def test_cross_field_rules_run_on_the_declared_values():
    with pytest.raises(SimConfigError, match="integer multiple"):
        sc.from_flat(SimulatorNodeConfig, {"dt_s": 0.003})
    with pytest.raises(SimConfigError, match="both set"):
        InitialCondition(phi_rad=(0.1,) * 9, theta_rad=(0.0,) * 10)


def test_rule_text_and_yaml_values():
    spec = sc.Spec(kind="float", low=0.0, low_open=True, high=1.0, high_open=True)
    assert sc.rule_text(spec) == "> 0, < 1"
    assert sc.format_yaml_value(1e-10) == "1.0e-10"
    assert yaml.safe_load(sc.format_yaml_value(1e-10)) == 1e-10
    assert sc.format_yaml_value(500.0) == "500.0"
    assert sc.format_yaml_value([0.05, 0.0]) == "[0.05, 0.0]"
    assert sc.format_yaml_value("/clock") == "/clock"
    assert yaml.safe_load(sc.format_yaml_value("a: b")) == "a: b"
    assert math.isclose(yaml.safe_load(sc.format_yaml_value(5.8e-3)), 5.8e-3)


def test_param_spec_is_the_declared_rule():
    spec = {s.name: s for s in simulator_schema()}["robot.n_links"]
    assert isinstance(spec, ParamSpec) and spec.spec == sc.flat_fields(sm.SnakeParams)[0].spec


# ------------------------------------------------------------------ runtime changes


@sc.config(key="demo", error=ValueError, title="demo parameter")
@dataclasses.dataclass(frozen=True)
class Demo:
    """A configuration with writable parameters and a cross-field rule."""

    gain: float = sc.field(1.0, unit="-", low=0.0, low_open=True, read_only=False,
                           description="a gain")
    limit: float = sc.field(2.0, unit="-", low=0.0, read_only=False, description="its limit")

    def __post_init__(self) -> None:
        sc.check_fields(self)
        if self.gain > self.limit:
            raise ValueError(f"demo.gain must be <= demo.limit, got {self.gain!r}")


def test_runtime_changes_run_the_same_checks():
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from snake_node_kit.params import declare

    ctx = Context()
    rclpy.init(context=ctx, domain_id=0)
    node = None
    try:
        node = Node("demo", context=ctx, start_parameter_services=False)
        applied = []
        assert declare(node, Demo, on_change=lambda old, new: applied.append((old, new))) \
            == Demo()
        bad, cross, good = node.set_parameters([Parameter("gain", value=0.0)]) + \
            node.set_parameters([Parameter("gain", value=3.0)]) + \
            node.set_parameters([Parameter("gain", value=1.5)])
        assert not bad.successful and "parameter 'gain' must be > 0" in bad.reason
        assert not cross.successful and "demo.gain must be <= demo.limit" in cross.reason
        assert good.successful and node.get_parameter("gain").value == 1.5
        # only the accepted change is applied, after rclpy set it, with both objects
        assert applied == [(Demo(), Demo(gain=1.5))]
        # the cross-field rule sees the values in force: limit 1.2 < gain 1.5 is refused
        low = node.set_parameters([Parameter("limit", value=1.2)])[0]
        assert not low.successful and "demo.gain must be <= demo.limit" in low.reason
        assert len(applied) == 1 and node.get_parameter("limit").value == 2.0
        # a node that applies nothing keeps every parameter read-only
        frozen = Node("frozen", context=ctx, start_parameter_services=False)
        declare(frozen, Demo)
        refused = frozen.set_parameters([Parameter("gain", value=1.5)])[0]
        frozen.destroy_node()
        assert refused.reason == "Trying to set a read-only parameter: gain."
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)


@pytest.mark.parametrize("overrides, message", [
    ({"control_period_s": -0.01}, "parameter 'control_period_s' must be > 0, got -0.01"),
    ({"control_period_s": 0.0}, "parameter 'control_period_s' must be > 0, got 0.0"),
    ({"dt_s": 5.0}, "parameter 'dt_s' must be <= 1, got 5.0"),
    ({"robot.n_links": 1}, "parameter 'robot.n_links' must be >= 3, got 1"),
])
def test_a_value_out_of_range_at_start_names_the_fields_rule(overrides, message):
    """The field's own check runs before rclpy's range check: never rclpy's 'Min: 0.0' for an
    exclusive bound; the parameters still end with their full descriptors."""
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from snake_node_kit.params import declare

    ctx = Context()
    rclpy.init(context=ctx, domain_id=0)
    nodes = []
    try:
        def make(values):
            nodes.append(Node("sim", context=ctx, start_parameter_services=False,
                              parameter_overrides=[Parameter(k, value=v)
                                                   for k, v in values.items()]))
            return nodes[-1]

        with pytest.raises(ParameterValueError) as exc:
            declare(make(overrides), SimulatorNodeConfig)
        assert str(exc.value) == message
        assert "Min" not in str(exc.value)
        node = make({"control_period_s": 0.02})
        assert declare(node, SimulatorNodeConfig).sim.control_period_s == 0.02
        d = node.describe_parameter("control_period_s")
        assert d.read_only and d.additional_constraints == "> 0, <= 10"
        assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == \
            (-1e300, 10.0)
        result = node.set_parameters([Parameter("control_period_s", value=0.05)])[0]
        assert not result.successful  # read-only after start
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)
