# Copyright 2026 nn_smo_ros maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""Configuration: the shipped YAML files load, bad values are refused with a clear message."""
import math
from pathlib import Path

import pytest

from nn_smo_ros.config import (PARAMETERS, Config, ConfigError, load_config, parse_override,
                               read_parameter_file, resolve_share_file)

CONFIGS = sorted(Path("config").glob("*.yaml"))


def test_there_is_a_config_per_benchmark():
    names = {load_config(p).plant.name for p in CONFIGS}
    assert names == {"rossler", "harmonic_oscillator", "sin_cos_oscillator", "sanfelice",
                     "sanfelice_modified", "three_tank", "reverse_duffing"}


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.stem)
def test_shipped_configs_are_valid(path):
    cfg = load_config(path)
    plant = cfg.plant
    assert len(cfg.x0) == plant.n and len(cfg.xhat0) == plant.n
    # The learned Riccati gain's filter (the configurations' default), or an Observer's.
    cfg.filter_settings() if cfg.observer.mode == "riccati" else cfg.observer_settings()
    cfg.observer_settings(mode="nn")  # its gain network's, and every Observer baseline's
    cfg.training_settings()
    assert cfg.input_signal().sample([0.0, 1.0]).shape == (2, plant.p)
    assert cfg["observer.model"].endswith(".pt")


def test_every_parameter_has_a_description_and_valid_default():
    for spec in PARAMETERS:
        assert spec.description, spec.name
        assert spec.check(spec.default) == spec.default


def _write(tmp_path, body):
    p = tmp_path / "c.yaml"
    p.write_text(body)
    return p


def test_unknown_key_is_refused_with_a_suggestion(tmp_path):
    p = _write(tmp_path, "/**:\n  ros__parameters:\n    observer:\n      k00: 1.0\n")
    with pytest.raises(ConfigError, match=r"unknown parameter\(s\) 'observer.k00' "
                                          r"\(did you mean observer.k0"):
        load_config(p)


@pytest.mark.parametrize("key,value,message", [
    ("observer.k0", -1.0, r"'observer.k0' = -1.0: expected >= 0.0"),
    ("observer.mode", "ekf", r"expected one of \['nn_smc'"),
    ("simulation.dt", "fast", r"expected a number"),
    ("training.adam_steps", 1.5, r"expected an integer"),
    ("gain_network.features", ["t", "v"], r"entries from .* \(not \['v'\]\)"),
    ("plant.name", "nope", r"unknown plant 'nope'"),
    ("plant.params.d", 1.0, r"plant 'sin_cos_oscillator' has no parameter\(s\) \['d'\]"),
])
def test_bad_values_are_refused(key, value, message):
    with pytest.raises(ConfigError, match=message):
        load_config(None, overrides={key: value})


def test_vector_lengths_are_checked():
    cfg = load_config(None, overrides={"simulation.x0": [1.0, 2.0, 3.0]})
    with pytest.raises(ConfigError, match=r"'simulation.x0' has 3 entries; "
                                          r"plant 'sin_cos_oscillator' has n = 2"):
        cfg.x0


def test_node_sections_override_the_wildcard(tmp_path):
    p = _write(tmp_path, "/**:\n  ros__parameters:\n    observer: {k0: 1.0}\n"
                         "observer_node:\n  ros__parameters:\n    observer: {k0: 2.0}\n")
    assert read_parameter_file(p)["observer.k0"] == 1.0
    assert read_parameter_file(p, "observer_node")["observer.k0"] == 2.0


@pytest.mark.parametrize("body,message", [
    ("a: [unclosed", "is not valid YAML"),
    ("- 1\n- 2\n", "must map node names"),
    ("other:\n  ros__parameters: {}\n", "has no '/\\*\\*' section"),
])
def test_malformed_files(tmp_path, body, message):
    with pytest.raises(ConfigError, match=message):
        load_config(_write(tmp_path, body))


def test_overrides_and_share_files():
    assert parse_override("simulation.x0=[1, 2]") == ("simulation.x0", [1, 2])
    with pytest.raises(ConfigError, match="must look like name=value"):
        parse_override("k0")
    assert resolve_share_file("sin_cos_oscillator.yaml", "config").is_file()
    with pytest.raises(ConfigError, match="cannot find 'nope.yaml'; looked at"):
        resolve_share_file("nope.yaml", "config")


@pytest.mark.ros
@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.stem)
def test_rcl_parses_every_config(path):
    """
    Check every config with rcl's own YAML parser, which is stricter than PyYAML.

    An unquoted y is a bool there.
    """
    import rclpy
    from rclpy.context import Context
    ctx = Context()
    rclpy.init(args=["--ros-args", "--params-file", str(path)], context=ctx)
    rclpy.shutdown(context=ctx)


def test_high_gain_structure_is_checked_at_start_up():
    cfg = load_config(None, overrides={"gain_network.structure": "high_gain",
                                       "gain_network.theta_init": 4.0})
    spec = cfg.gain_network_spec()
    assert spec["structure"] == "high_gain" and spec["theta_init"] == 4.0
    assert spec["chain"] == [0, 1]  # system 3 measured at x1: x1 -> x2
    assert load_config(None).gain_network_spec()["chain"] == []
    with pytest.raises(ConfigError, match=r"'high_gain' needs a plant with one output; "
                                          r"'fully_measured_oscillator' has m = 2"):
        load_config(None, overrides={"plant.name": "helper_plants:FullyMeasuredOscillator",
                                     "gain_network.structure": "high_gain"})


def test_the_parameter_reference_is_generated_from_the_schema():
    """
    Check that docs/parameters.md is what the schema says.

    Regenerate it with ``python -m nn_smo_ros.parameter_docs --output docs/parameters.md``.
    """
    from nn_smo_ros.parameter_docs import GROUPS, parameters_markdown
    text = parameters_markdown()
    assert {p.name.split(".")[0] for p in PARAMETERS} <= set(GROUPS)  # every group described
    assert all(f"| `{p.name}` |" in text for p in PARAMETERS)
    documented = (Path(__file__).resolve().parent.parent / "docs" / "parameters.md").read_text()
    assert documented == text, ("docs/parameters.md is out of date: run python -m "
                                "nn_smo_ros.parameter_docs --output docs/parameters.md")


def test_each_node_declares_only_what_it_uses_and_cannot_read_the_rest():
    from nn_smo_ros.config import NODE_PARAMETERS, Config, selected_specs
    for executable, selection in NODE_PARAMETERS.items():
        assert selected_specs(selection), executable  # every group and name exists
    names = [s.name for s in selected_specs(NODE_PARAMETERS["observer_node"])]
    assert "simulation.dt" in names and "observer.k0" in names and "qos.depth" in names
    assert not any(n.startswith(("training.", "gain_network.", "simulator.")) for n in names)
    cfg = Config({"observer.k0": 2.0}, declared=names)
    assert cfg["observer.k0"] == 2.0 and cfg.observer_settings(mode="nn").k0 == 2.0
    with pytest.raises(ConfigError, match="'training.horizon' is not a parameter of this node"):
        cfg["training.horizon"]
    assert cfg.with_overrides({"observer.k0": 3.0}).declared == cfg.declared
    # A node without the plant builds none (nothing to validate against it).
    recorder = Config({"recorder.flush_period": 0.5}, declared=[
        s.name for s in selected_specs(NODE_PARAMETERS["bag_recorder"])])
    assert recorder["recorder.flush_period"] == 0.5 and recorder._plant is None
    with pytest.raises(ConfigError, match="'observer.k0' is not a parameter"):
        recorder["observer.k0"]
    with pytest.raises(ValueError, match="no parameter or group"):
        selected_specs(["observers"])
    # The typed views read the same values; a group the node declares only in part (the
    # observer's simulation.dt alone) has no view, and its one value its own property.
    assert cfg.observer.k0 == 2.0 and cfg.dt == 0.01
    with pytest.raises(ConfigError, match="does not declare simulation.integrator, .* of the "
                                          "'simulation' group"):
        cfg.simulation
    with pytest.raises(ConfigError, match="does not declare training.design"):
        cfg.training


def test_each_group_s_typed_values_are_its_schema_field_for_field():
    """The dataclasses are written out (static types); this keeps them the schema's."""
    import typing
    from dataclasses import fields
    from nn_smo_ros.config.groups import GROUP_PARAMETERS, SPECS
    kinds = {"bool": bool, "int": int, "float": float, "str": str,
             "float[]": typing.Tuple[float, ...], "str[]": typing.Tuple[str, ...]}
    groups = {name.split(".")[0] for name in SPECS}
    assert set(GROUP_PARAMETERS) == groups - {"plant"}  # plant.*: Config.plant, the model
    cfg = load_config(Path(__file__).resolve().parent.parent / "config" / "rossler.yaml")
    for group, cls in GROUP_PARAMETERS.items():
        hints = typing.get_type_hints(cls)
        declared = [s for s in SPECS.values() if s.name.split(".")[0] == group]
        assert [f"{group}.{f.name}" for f in fields(cls)] == [s.name for s in declared]
        assert [hints[f.name] for f in fields(cls)] == [kinds[s.kind] for s in declared]
        view = getattr(cfg, group)
        assert isinstance(view, cls) and view is getattr(cfg, group)  # built once
        for f in fields(cls):
            value = cfg[f"{group}.{f.name}"]
            assert getattr(view, f.name) == (tuple(value) if isinstance(value, list) else value)
    # Frozen, lists as tuples: a caller cannot change the configuration through it.
    with pytest.raises(AttributeError):
        cfg.observer.k0 = 1.0
    assert isinstance(cfg.observer.xhat0, tuple)


def test_the_bag_tools_and_the_schema_load_no_torch():
    """
    Check that validating a parameter file and starting the bag tools import no torch.

    Torch takes seconds to import on a small machine: a recorder that spent them before
    subscribing lost the start of what it was started to record.
    """
    import subprocess
    import sys
    code = (
        "import sys\n"
        "import nn_smo_ros.nodes.recorder, nn_smo_ros.nodes.player\n"
        "from nn_smo_ros.config import NODE_PARAMETERS, Config, read_parameter_file, "
        "selected_specs\n"
        "from nn_smo_ros.core.choices import INTEGRATOR_NAMES, MODES\n"
        "names = [s.name for s in selected_specs(NODE_PARAMETERS['bag_recorder'])]\n"
        "values = read_parameter_file(sys.argv[1], 'bag_recorder')\n"
        "Config({k: v for k, v in values.items() if k in names}, declared=names)\n"
        "assert 'torch' not in sys.modules, 'torch was imported'\n"
        "from nn_smo_ros.core.integrators import INTEGRATORS\n"
        "from nn_smo_ros.core.observer import MODES as OBSERVER_MODES\n"
        "assert tuple(INTEGRATORS) == INTEGRATOR_NAMES and OBSERVER_MODES is MODES\n")
    config = Path(__file__).resolve().parent.parent / "config" / "sin_cos_oscillator.yaml"
    done = subprocess.run([sys.executable, "-c", code, str(config)], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr


def test_the_simulated_plant_takes_its_own_coefficients_and_the_model_keeps_its():
    """Check ``simulation.plant_params``: a model mismatch is configuration, not code."""
    cfg = Config({"plant.name": "sin_cos_oscillator", "plant.params.c": 0.9,
                  "simulation.plant_params.a": 1.1, "simulation.plant_params.b": 1.1})
    assert cfg.plant.params == {"a": 1.0, "b": 1.0, "c": 0.9}         # the observer's model
    assert cfg.truth_plant.params == {"a": 1.1, "b": 1.1, "c": 0.9}   # the real plant
    assert cfg.with_overrides({"observer.k0": 1.0}).truth_plant.params == cfg.truth_plant.params
    nominal = Config({"plant.name": "sin_cos_oscillator"})
    assert nominal.truth_plant is nominal.plant
    with pytest.raises(ConfigError, match=r"simulation.plant_params: .*\['d'\]"):
        Config({"plant.name": "sin_cos_oscillator", "simulation.plant_params.d": 1.0})
    with pytest.raises(ConfigError, match="'simulation.plant_params.a' = 'x': expected a number"):
        Config({"plant.name": "sin_cos_oscillator", "simulation.plant_params.a": "x"})


def test_simulated_measurements_come_from_the_simulated_plant():
    import torch

    from nn_smo_ros.experiment import simulate_measurements
    x0 = torch.tensor([[1.0, 1.0]], dtype=torch.float64)
    nominal = Config({"plant.name": "sin_cos_oscillator"})
    real = nominal.with_overrides({"simulation.plant_params.a": 1.1})
    a, b = (simulate_measurements(c, x0, 1.0, seed=0) for c in (nominal, real))
    assert torch.equal(a.x[:, 0], b.x[:, 0]) and not torch.allclose(a.x[:, -1], b.x[:, -1])
    # One Euler step of the perturbed plant, by hand.
    dt = nominal["simulation.dt"]
    expected = 1.0 + dt * (1.0 + 1.1 * math.sin(1.0))
    assert b.x[0, 1, 0].item() == pytest.approx(expected, rel=1e-12)
