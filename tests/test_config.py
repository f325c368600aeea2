"""One from_dict for every config dataclass; units and descriptions live in field metadata
and the FMU parameters that mirror config fields take theirs from there."""

from __future__ import annotations

import pytest

from helix_cosim.config import field_docs, from_dict
from helix_cosim.control.controller import ControllerConfig
from helix_cosim.flow.config import FlowConfig
from helix_cosim.fmi.build import adapter_class, controller_recipe
from helix_cosim.fmi.helix_turbine import HelixTurbine
from helix_cosim.turbine.actuator import ActuatorParameters


@pytest.mark.parametrize(("build", "match"), [
    (lambda: ActuatorParameters.from_dict({"max_rat": 0.1}),
     "unknown actuator parameter key 'max_rat'; allowed keys: natural_frequency, "),
    (lambda: ControllerConfig.from_dict({"kp": 1.0}), "unknown ControllerConfig key 'kp'"),
    (lambda: FlowConfig.from_dict({"grid": {"cell": 10.0, "dx": 5.0}}),
     r"unknown grid key 'dx' of a stretched grid; allowed keys: cell, .*\(or nx, ny, nz"),
    (lambda: FlowConfig.from_dict({"turbines": [{"y": 1.0}]}),
     r"turbine needs key 'x' \(hub position x, m\)"),
    (lambda: FlowConfig.from_dict({"output": ["x"]}), "output must be a dict"),
])
def test_every_config_refuses_a_bad_key_naming_table_and_allowed_keys(build, match) -> None:
    with pytest.raises(ValueError, match=match):
        build()


def test_from_dict_converts_and_keeps_defaults() -> None:
    act = from_dict(ActuatorParameters, {"dead_time": "0.2"}, "actuator",
                    convert={"dead_time": float})
    assert act.dead_time == 0.2 and act.max_rate == ActuatorParameters().max_rate


def test_fmu_parameters_take_unit_and_description_from_the_fields() -> None:
    """The actuator_* parameters of the turbine FMU and the config parameters of a controller
    FMU are the config fields: same names, units, descriptions and defaults."""
    turbine = {s.name: s for s in HelixTurbine.variable_specs()}
    docs = field_docs(ActuatorParameters)
    assert len(docs) == 8
    for name, (unit, text) in docs.items():
        spec = turbine[f"actuator_{name}"]
        assert (spec.unit, spec.description) == (unit, text)
        assert spec.start == getattr(ActuatorParameters(), name)
    greedy = adapter_class(controller_recipe("greedy"))  # generated from the registry
    controller = {s.name: s for s in greedy.variable_specs()}
    config = field_docs(ControllerConfig)
    assert set(config) == set(ControllerConfig.field_names())
    for name, (unit, text) in config.items():
        assert (controller[name].unit, controller[name].description) == (unit, text)
    assert config["rated_power"][0] == "W" and docs["max_acceleration"][0] == "rad/s2"
