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

"""
Integration: the real node executables on loopback DDS (each test in its own domain).

The processes are the installed console scripts; the test node runs in its own rclpy
context and waits on topics with timeouts.
"""
import math
import time

import numpy as np
import pytest
import torch
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from nn_smo_ros.config import load_config
from nn_smo_ros.core import InputSignal, simulate
from nn_smo_ros.core.online import OnlineObserver
from nn_smo_ros.experiment import configured_observer
from nn_smo_ros.nodes.messages import to_joint_state
from ros_harness import REPO, RosHarness

pytestmark = pytest.mark.ros
TOPICS = ["true_state", "estimated_state", "estimated_output", "output_error"]
# Reliable, and every history (writers, readers, the collector's) holds 6 s of a topic at
# 5x real time: a best-effort collector with 0.4 s of history lost 10 % of the samples
# of a run when CI's two cores were busy, and a test of convergence must see them all.
RELIABLE = ["-p", "qos.reliability:=reliable", "-p", "qos.depth:=3000"]


@pytest.fixture()
def ros(tmp_path):
    harness = RosHarness(tmp_path, TOPICS, reliable=True, depth=3000)
    yield harness
    harness.close()


def _run_plant_and_observer(ros, config, horizon, rate_factor, extra=()):
    common = ["--params-file", str(REPO / "config" / config), *RELIABLE,
              "-p", f"simulation.horizon:={float(horizon)}", *extra]
    ros.start_observed_plant(common, simulator_args=[
        "-p", f"simulator.rate_factor:={float(rate_factor)}"])
    steps = int(round(horizon / load_config(REPO / "config" / config)["simulation.dt"])) + 1
    assert ros.wait_exit("plant_simulator_node", horizon / rate_factor + 60) == 0
    ros.spin_until(lambda: ros.node.count("estimated_state") >= steps
                   or time.monotonic() - ros.node.last_arrival > 1.0, 30, "the last estimates")
    t, x, xhat = ros.node.aligned("true_state", "estimated_state")
    # On two loaded cores DDS may still drop a few samples at hundreds of Hz (the observer
    # then bridges the gap by prediction); the latency/loss benchmarks measure that.
    assert t.size >= 0.98 * steps, f"only {t.size} of {steps} estimates matched by stamp"
    assert x[0].tolist() == load_config(REPO / "config" / config).x0  # the run's start was seen
    return t - t[0], x, xhat


@pytest.mark.slow
def test_converges_on_system3(ros):
    t, x, xhat = _run_plant_and_observer(ros, "sin_cos_oscillator.yaml", 20.0, 5.0)
    err = np.linalg.norm(x - xhat, axis=1)
    assert err[0] > 0.5  # it starts far off: x0 = [1, 1], xhat0 = [1, 2]
    # Stated in the README: within 0.05 from t = 8 s on, below 0.005 at 20 s.
    assert err[t >= 8.0].max() < 0.05, err[t >= 8.0].max()
    assert err[-1] < 0.005, err[-1]
    assert ros.node.names["estimated_state"] == ["x1", "x2"]


@pytest.mark.slow
def test_runs_with_no_parameters_on_the_default_plant_and_its_shipped_model(ros):
    """
    Check ``ros2 run nn_smo_ros observer_node`` with nothing set.

    It runs the default plant (system 3) and its shipped learned Riccati gain. The plant is
    simulated as the shipped configuration simulates it (RK4 in 2 sub-steps): the
    simulator's bare default, one Euler step per sample, is a truth O(dt) off the observer's
    RK4 model, and a gain trained on noisy outputs sits at that offset (3.5e-2).
    """
    ros.start_observed_plant([*RELIABLE, "-p", "simulation.horizon:=10.0"],
                             simulator_args=["-p", "simulator.rate_factor:=5.0",
                                             "-p", "simulation.integrator:=rk4",
                                             "-p", "simulation.substeps:=2"])
    assert ros.wait_exit("plant_simulator_node", 70) == 0
    ros.spin_until(lambda: ros.node.count("estimated_state") >= 1001
                   or time.monotonic() - ros.node.last_arrival > 1.0, 30, "the last estimates")
    t, x, xhat = ros.node.aligned("true_state", "estimated_state")
    t = t - t[0]
    err = np.linalg.norm(x - xhat, axis=1)
    assert t.size >= 980 and err[0] > 0.5
    assert err[t >= 5.0].max() < 0.05, err[t >= 5.0].max()


@pytest.mark.slow
def test_converges_on_three_tanks_with_inputs(ros):
    """System 6, experiment 2: square-wave pumps, only the middle tank measured."""
    t, x, xhat = _run_plant_and_observer(ros, "three_tank_exp2.yaml", 300.0, 30.0)
    err = np.linalg.norm(x - xhat, axis=1)
    assert (xhat >= 0).all()  # levels stay physical
    # Stated in the README: error norm below 3 cm and below a fifth of the initial one
    # from t = 250 s on (the tanks' time constants are minutes).
    late = err[t >= 250.0]
    assert late.max() < 0.03 and late.max() < 0.2 * err[0], (err[0], late.max())


def test_parameters_load_from_yaml_and_are_declared(ros, tmp_path):
    config = tmp_path / "observer.yaml"
    text = (REPO / "config/sin_cos_oscillator.yaml").read_text()
    config.write_text(text + "observer:\n  ros__parameters:\n    observer:\n      k0: 2.5\n"
                             "      stale_after: 0.25\n")
    ros.start("observer_node", "--params-file", str(config))
    get = ros.node.create_client(GetParameters, "/observer/get_parameters")
    describe = ros.node.create_client(DescribeParameters, "/observer/describe_parameters")
    names = ["observer.k0", "observer.stale_after", "plant.name", "simulation.dt"]
    values = ros.call(get, GetParameters.Request(names=names), 30, "get_parameters").values
    assert values[0].double_value == 2.5  # node section overrides /**
    assert values[1].double_value == 0.25
    assert values[2].string_value == "sin_cos_oscillator"
    assert values[3].double_value == 0.01
    # Only what the observer uses is declared: the file's training.* and gain_network.*
    # (for the tools) are left alone, and so is the rest of simulation.*.
    lister = ros.node.create_client(ListParameters, "/observer/list_parameters")
    declared = set(ros.call(lister, ListParameters.Request(), 30, "list_parameters").result.names)
    groups = {name.split(".")[0] for name in declared if "." in name}
    assert groups == {"plant", "simulation", "observer", "qos"}, groups
    assert "simulation.dt" in declared and "simulation.integrator" not in declared
    d = ros.call(describe, DescribeParameters.Request(names=["observer.k0"]), 30,
                 "describe_parameters").descriptors[0]
    assert "K0" in d.description and d.floating_point_range[0].from_value == 0.0


@pytest.mark.parametrize("override,message", [
    ("observer.model:=/nonexistent/model.pt",
     "model file not found: cannot find '/nonexistent/model.pt'"),
    ("observer.k00:=1.0", "unknown parameter(s) 'observer.k00' (did you mean observer.k0"),
    ("observer.k0:=-1.0", "observer.k0"),
    # A shipped gain network (by its name under share/) in the default filter mode: said
    # by name, and what would run it.
    ("observer.model:=gain_network/sin_cos_oscillator_x1.pt",
     "holds a gain network, which observer mode 'riccati' cannot run; run it with "
     "observer.mode: nn or nn_smc"),
])
def test_refuses_to_start(ros, override, message):
    ros.start("observer_node", "--params-file", str(REPO / "config/sin_cos_oscillator.yaml"),
              "-p", override)
    assert ros.wait_exit("observer_node", 30) == 2
    assert message in ros.log("observer_node")


def test_mismatched_or_corrupt_model_is_refused(ros, tmp_path):
    ros.start("observer_node", "--params-file", str(REPO / "config/rossler.yaml"),
              "-p", f"observer.model:={REPO / 'models/sin_cos_oscillator_x1.pt'}", tag="mismatch")
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes((REPO / "models/sin_cos_oscillator_x1.pt").read_bytes()[:5000])
    ros.start("observer_node", "--params-file", str(REPO / "config/sin_cos_oscillator.yaml"),
              "-p", f"observer.model:={corrupt}", tag="corrupt")
    assert ros.wait_exit("mismatch", 30) == 2
    assert "plant: model 'sin_cos_oscillator', configured 'rossler'" in ros.log("mismatch")
    assert ros.wait_exit("corrupt", 30) == 2
    assert "is not a readable TorchScript archive" in ros.log("corrupt")


@pytest.mark.slow
def test_bad_messages_are_counted_and_skipped_reset_and_diagnostics(ros):
    """
    Check that bad messages are counted and skipped, and the reset and diagnostics.

    The test node plays the sensor: good measurements of a simulated plant, with every
    kind of bad message mixed in. Each good one must produce an estimate; bad ones none.
    """
    cfg = load_config(REPO / "config/sin_cos_oscillator.yaml")
    plant = cfg.plant
    traj = simulate(plant, torch.tensor([cfg.x0], dtype=torch.float64), InputSignal(), 0.01, 1000)
    diagnostics = []
    ros.node.create_subscription(DiagnosticArray, "/diagnostics", diagnostics.append, 10)
    pub = ros.node.create_publisher(JointState, "measured_output",
                                    QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    ros.start("observer_node", "--params-file", str(REPO / "config/sin_cos_oscillator.yaml"),
              *RELIABLE, "-p", "observer.diagnostics_period:=0.2",
              # This test counts one estimate per measurement; the dropout prediction
              # (test_faults.py) would add estimates whenever this test pauses.
              "-p", "observer.predict_after:=0.0")
    ros.spin_until(lambda: pub.get_subscription_count() >= 1 and
                   ros.node.count_publishers("estimated_state") >= 1, 30, "the observer")
    origin = 1000.0  # sensor stamps need not start at 0

    def good(k):
        return to_joint_state(origin + float(traj.t[k]), plant.output_names, traj.y[0, k].numpy())

    def bad(kind, k):
        t = origin + float(traj.t[k])
        if kind == "non_finite":
            return to_joint_state(t + 0.001, plant.output_names, np.array([math.nan]))
        if kind == "wrong_length":
            return to_joint_state(t + 0.001, plant.output_names, np.array([1.0, 2.0]))
        if kind == "wrong_names":
            return to_joint_state(t + 0.001, ["x2"], np.array([1.0]))
        if kind == "stamp_repeated":
            return to_joint_state(t, plant.output_names, np.array([0.5]))
        if kind == "stamp_backwards":
            return to_joint_state(t - 0.05, plant.output_names, np.array([0.5]))
        raise AssertionError(kind)

    kinds = ["non_finite", "wrong_length", "wrong_names", "stamp_repeated", "stamp_backwards"]
    per_kind = 20
    for k in range(1001):
        pub.publish(good(k))
        if 100 <= k < 100 + per_kind * len(kinds):
            pub.publish(bad(kinds[(k - 100) % len(kinds)], k))
        ros.spin_until(lambda: ros.node.count("estimated_state") >= k + 1, 10, f"estimate {k}")
    assert ros.node.count("estimated_state") == 1001  # bad messages produced nothing
    est = np.stack([v for _, v in ros.node.samples["estimated_state"]])
    assert np.isfinite(est).all()
    err = np.linalg.norm(est - traj.x[0].numpy(), axis=1)
    assert err[800:].max() < 0.05, "it kept converging through the bad messages"

    def latest_values():
        return {kv.key: kv.value for kv in diagnostics[-1].status[0].values} if diagnostics else {}
    ros.spin_until(lambda: latest_values().get("accepted") == "1001", 10,
                   "diagnostics to catch up")
    values = latest_values()
    for kind in kinds:
        assert values[f"rejected.{kind}"] == str(per_kind), (kind, values)
    assert float(values["tick_compute_us_median"]) > 0
    assert "sin_cos_oscillator_x1.pt sha256:" in values["model"]
    assert values["step_backend"] == "numpy"  # the fast path, checked against the module
    assert "skipped a message on measured_output (non_finite)" in ros.log("observer_node")

    # ~/reset: the filter starts again from xhat0 and P0. The learned Riccati gain publishes
    # x̂(k|k), which has used y_k: the next estimate is a fresh observer's first one.
    client = ros.node.create_client(Trigger, "/observer/reset")
    assert ros.call(client, Trigger.Request(), 20, "the reset service").success
    pub.publish(to_joint_state(origin + 20.0, plant.output_names, np.array([0.3])))
    ros.spin_until(lambda: ros.node.count("estimated_state") == 1002, 10, "estimate after reset")
    fresh = OnlineObserver(configured_observer(cfg).observer, cfg.xhat0)
    first = fresh.update(origin + 20.0, np.array([0.3])).filtered
    np.testing.assert_allclose(ros.node.samples["estimated_state"][-1][1], first,
                               rtol=0, atol=1e-12)
    assert abs(first[0] - 0.3) < 0.1 * abs(cfg.xhat0[0] - 0.3)  # it has used y = x1 = 0.3

    # A jump back in time (a bag played in a loop) re-initialises cleanly, too, once
    # observer.time_jump_confirm (5) samples confirm the new time base.
    for k in range(5):
        pub.publish(to_joint_state(origin + 1.0 + 0.01 * k, plant.output_names, np.array([0.3])))
    ros.spin_until(lambda: ros.node.count("estimated_state") == 1007, 10,
                   "estimate after the jump")
    t_jump, x_jump = ros.node.samples["estimated_state"][-5]
    assert t_jump == pytest.approx(origin + 1.0)
    np.testing.assert_allclose(x_jump, first, rtol=0, atol=1e-12)  # started again, as above
    ros.spin_until(lambda: latest_values().get("event.time_jump_reset") == "1", 10,
                   "the time jump in diagnostics")


def test_sim_time_with_clock(ros):
    """Faster than real time with /clock: use_sim_time consumers follow the simulator."""
    from rosgraph_msgs.msg import Clock
    clocks, diagnostics = [], []
    ros.node.create_subscription(Clock, "/clock", clocks.append, 10)
    ros.node.create_subscription(DiagnosticArray, "/diagnostics", diagnostics.append, 10)
    common = ["--params-file", str(REPO / "config/sin_cos_oscillator.yaml"), *RELIABLE,
              "-p", "simulation.horizon:=3.0"]
    ros.start_observed_plant(
        common,
        observer_args=["-p", "use_sim_time:=true", "-p", "observer.diagnostics_period:=0.1"],
        simulator_args=["-p", "simulator.publish_clock:=true", "-p", "simulator.rate_factor:=2.0"])
    assert ros.wait_exit("plant_simulator_node", 60) == 0
    ros.spin_until(lambda: ros.node.count("estimated_state") >= 301
                   or time.monotonic() - ros.node.last_arrival > 1.0, 30, "the last estimates")
    stamps = np.array([t for t, _ in ros.node.samples["estimated_state"]])
    # Simulated time starts at 1 s (SIM_TIME_ORIGIN: a stamp of 0 is ROS's "not set").
    assert stamps.size >= 295 and stamps[0] == pytest.approx(1.0)
    steps = np.diff(stamps) / 0.01
    assert steps == pytest.approx(np.round(steps)) and (np.round(steps) >= 1).all()  # sim time
    assert clocks and clocks[-1].clock.sec <= 4
    # The observer's own clock (diagnostics stamps) is the simulated one, not wall time.
    ros.spin_until(lambda: any(0 < d.header.stamp.sec + d.header.stamp.nanosec * 1e-9 <= 4.1
                               for d in diagnostics), 30, "diagnostics stamped in sim time")


def test_simulator_started_without_parameters_runs_until_stopped(ros):
    """
    Check that the simulator started without parameters runs until stopped.

    ``plant_simulator_node`` as a user starts it, with no horizon set: it goes on past
    the tools' 20 s (here at 20x real time: 25 s of simulated time in about 1.3 s), and
    ends cleanly on SIGINT.
    """
    from nn_smo_ros.nodes.collector import stop_node
    proc = ros.start("plant_simulator_node", *RELIABLE, "-p", "simulator.rate_factor:=20.0")

    def simulated() -> float:
        """
        Return the latest true-state stamp (s).

        Simulated time from 1 s when faster than real time.
        """
        return max((t for t, _ in ros.node.samples.get("true_state", [])), default=-1.0)
    ros.spin_until(lambda: simulated() > 25.0 or proc.poll() is not None, 120,
                   "25 s of simulated time")
    assert proc.poll() is None, ros.logs()
    assert "until stopped (simulation.horizon = 0)" in ros.log("plant_simulator_node")
    assert stop_node(proc) == 0


def _riccati_model(path, coefficient_scale):
    """Write a Riccati-gain file for system 3, its model calibrated by ``coefficient_scale``."""
    from nn_smo_ros.core.model_file import build_riccati_metadata, save_model
    from nn_smo_ros.core.riccati import RiccatiGain
    cfg = load_config(REPO / "config/sin_cos_oscillator.yaml")
    plant = cfg.plant
    gain = RiccatiGain(plant.n, plant.m, q=1e-3, r=1e-4, p0=3.0, k0=0.5, boundary_layer=1.0,
                       alpha=0.01, coefficients=dict(plant.params))
    with torch.no_grad():
        gain.log_coefficient_scale.fill_(math.log(coefficient_scale))
    save_model(gain, build_riccati_metadata(plant, gain, cfg["simulation.dt"],
                                            cfg["observer.integrator"], {}), path)
    return cfg, gain


def _assert_offline_filtered(cfg, gain, t, y, xhat):
    """Check published estimates ``xhat`` against the offline filter's x̂(k|k) on ``y``."""
    from nn_smo_ros.core.riccati import RiccatiObserver
    offline = RiccatiObserver(cfg.plant, cfg.filter_settings(), gain)
    with torch.no_grad():
        out = offline.rollout(torch.from_numpy(t - t[0]),
                              torch.zeros(t.size, 0, dtype=torch.float64),
                              torch.from_numpy(y)[None],
                              torch.tensor([cfg.xhat0], dtype=torch.float64))
    np.testing.assert_allclose(xhat[:-1], out.filtered[0].numpy(), rtol=0, atol=1e-9)


@pytest.mark.slow
def test_riccati_mode_runs_the_model_file_s_filter_and_publishes_x_k_given_k(ros, tmp_path):
    """
    Check ``observer.mode:=riccati`` on a plant 10 % off the datasheet (issue 17).

    The model file's calibrated coefficients match the simulated plant's; what the node
    publishes at each stamp is the filtered estimate x̂(k|k) that the same filter computes
    offline from the same measurements.
    """
    model = tmp_path / "sin_cos_riccati.pt"
    cfg, gain = _riccati_model(model, 1.1)
    truth = [f"simulation.plant_params.{k}:={1.1 * v}" for k, v in cfg.plant.params.items()]
    common = ["--params-file", str(REPO / "config/sin_cos_oscillator.yaml"), *RELIABLE,
              "-p", "simulation.horizon:=8.0"]
    ros.start_observed_plant(common, observer_args=[
        "-p", "observer.mode:=riccati", "-p", f"observer.model:={model}"],
        simulator_args=["-p", "simulator.rate_factor:=4.0",
                        *[a for item in truth for a in ("-p", item)]])
    assert ros.wait_exit("plant_simulator_node", 70) == 0
    ros.spin_until(lambda: ros.node.count("estimated_state") >= 801
                   or time.monotonic() - ros.node.last_arrival > 1.0, 30, "the last estimates")
    log = ros.log("observer_node")
    assert "mode 'riccati' (learned Riccati gain, SMC K0 = 0.5" in log, log
    t, y, xhat = ros.node.aligned("measured_output", "estimated_state")
    assert t.size >= 780
    _assert_offline_filtered(cfg, gain, t, y, xhat)
    t_true, x, xhat_true = ros.node.aligned("true_state", "estimated_state")
    err = np.linalg.norm(x - xhat_true, axis=1)
    assert err[0] > 0.3 and err[t_true - t_true[0] >= 4.0].max() < 0.05, err
    # Its SMC constants are the file's: a change at run time is refused, saying why.
    setter = ros.node.create_client(SetParameters, "/observer/set_parameters")
    result = ros.call(setter, SetParameters.Request(parameters=[Parameter(
        "observer.k0", value=2.0).to_parameter_msg()]), 30, "set_parameters").results[0]
    assert not result.successful and "are the model file's" in result.reason, result.reason
    # ROS's own parameters still pass: rclpy acts on them, and no SMC constant is touched.
    result = ros.call(setter, SetParameters.Request(parameters=[Parameter(
        "use_sim_time", value=False).to_parameter_msg()]), 30, "set_parameters").results[0]
    assert result.successful, result.reason


def test_a_riccati_model_is_refused_in_a_gain_network_mode(ros, tmp_path):
    model = tmp_path / "sin_cos_riccati.pt"
    _riccati_model(model, 1.0)
    ros.start("observer_node", "--params-file", str(REPO / "config/sin_cos_oscillator.yaml"),
              "-p", f"observer.model:={model}", "-p", "observer.mode:=nn")
    assert ros.wait_exit("observer_node", 30) == 2
    assert ("holds a learned Riccati gain, which observer mode 'nn' cannot run; run it with "
            "observer.mode: riccati") in ros.log("observer_node")


@pytest.mark.slow
def test_the_fleet_runs_a_riccati_file_each_plant_with_its_own_covariance(tmp_path):
    """
    Check ``fleet_observer_node`` in ``observer.mode:=riccati`` (issue 17: the fleet too).

    One of its two plants is simulated; its estimates are the offline filter's x̂(k|k) on
    the same measurements, so the idle plant's covariance never touched it.
    """
    model = tmp_path / "sin_cos_riccati.pt"
    cfg, gain = _riccati_model(model, 1.0)
    topics = ["/a/measured_output", "/a/estimated_state"]
    ros = RosHarness(tmp_path, topics, reliable=True, depth=3000)
    try:
        config = str(REPO / "config/sin_cos_oscillator.yaml")
        ros.start("fleet_observer_node", "--params-file", config, *RELIABLE,
                  "-p", "observer.mode:=riccati", "-p", f"observer.model:={model}",
                  "-p", 'fleet.namespaces:=["/a", "/b"]')
        ros.spin_until(lambda: ros.node.count_publishers("/a/estimated_state") >= 1, 30,
                       "the fleet observer's publishers")
        ros.start("plant_simulator_node", "--params-file", config, *RELIABLE,
                  "-p", "simulation.horizon:=3.0", "-p", "simulator.rate_factor:=2.0",
                  "-p", "simulator.wait_for_subscribers:=2", "-p", "simulator.wait_timeout:=30.0",
                  "-r", "__ns:=/a", tag="sim")
        assert ros.wait_exit("sim", 60) == 0
        ros.spin_until(lambda: ros.node.count("/a/estimated_state") >= 301
                       or time.monotonic() - ros.node.last_arrival > 2.0, 30, "the estimates")
        assert "mode 'riccati' (learned Riccati gain" in ros.log("fleet_observer_node")
        t, y, xhat = ros.node.aligned("/a/measured_output", "/a/estimated_state")
        assert t.size >= 290
        _assert_offline_filtered(cfg, gain, t, y, xhat)
    finally:
        ros.close()
