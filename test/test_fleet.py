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

"""A fleet observer gives every plant exactly what a single observer would."""
from pathlib import Path

import numpy as np
import pytest
import torch

from nn_smo_ros.config import load_config
from nn_smo_ros.core import InputSignal, Observer, simulate
from nn_smo_ros.core.fleet import FleetObserver
from nn_smo_ros.core.model_file import load_model
from nn_smo_ros.core.online import OnlineObserver, Rejected
from nn_smo_ros.core.riccati import RiccatiGain, RiccatiObserver
from nn_smo_ros.experiment import run_as_trained

REPO = Path(__file__).resolve().parent.parent


def _riccati(cfg):
    """Return a learned Riccati observer of the configured plant, every coefficient calibrated."""
    plant = cfg.plant
    coefficients = plant.calibratable_params()
    gain = RiccatiGain(plant.n, plant.m, q=1e-4, r=1e-4, p0=0.5, k0=0.5, boundary_layer=0.5,
                       alpha=0.01, coefficients=coefficients)
    with torch.no_grad():
        gain.log_coefficient_scale.fill_(0.03)
    return RiccatiObserver(plant, cfg.filter_settings(), gain)


def _gain_network(config):
    """Return the configuration running its shipped gain network as trained, and its Observer."""
    cfg = load_config(REPO / "config" / config)
    name = Path(cfg["observer.model"]).name  # the tanks' configurations name the folder
    module, metadata = load_model(REPO / "models" / "gain_network" / name)
    cfg = run_as_trained(cfg, metadata)
    return cfg, Observer(cfg.plant, cfg.observer_settings(), module)


@pytest.mark.parametrize("design", ["gain_network", "riccati"])
@pytest.mark.parametrize("config", ["sin_cos_oscillator.yaml", "three_tank_exp2.yaml"])
def test_fleet_matches_separate_observers_through_gaps_rejections_and_resets(config, design):
    cfg = load_config(REPO / "config" / config)
    # A filter's plants each carry their own covariance: none may leak into another's.
    cfg, observer = _gain_network(config) if design == "gain_network" else (cfg, _riccati(cfg))
    plant = cfg.plant
    dt, count, steps = cfg["simulation.dt"], 5, 300
    lo, hi = (torch.tensor(v, dtype=torch.float64) for v in plant.x0_range)
    x0 = lo + (hi - lo) * torch.rand(count, plant.n, generator=torch.Generator().manual_seed(3))
    signal = cfg.input_signal() if plant.p else InputSignal()
    traj = simulate(plant, x0, signal, dt, steps)
    fleet = FleetObserver(observer, cfg.xhat0, count)
    single = [OnlineObserver(observer, cfg.xhat0) for _ in range(count)]
    assert fleet.backend == "numpy"
    origin = [100.0 * i for i in range(count)]  # each plant on its own time base
    for k in range(steps):
        batch = []
        for i in range(count):
            if i == 1 and 100 <= k < 130:
                continue  # a dropout: bridged by prediction on the next sample
            y = traj.y[i, k].numpy().copy()
            if i == 2 and k == 50:
                y[:] = np.nan  # a bad sample: rejected, nothing changes
            batch.append((i, origin[i] + float(traj.t[k]), y))
        if k == 200:
            batch.append((3, origin[3] + float(traj.t[k]), traj.y[3, k].numpy()))  # repeated stamp
            batch.append((4, 0.0, traj.y[4, k].numpy()))  # a jump back: re-initialises
        if plant.p:  # each plant its own input: one plant's may not reach another
            for i in range(count):
                u = traj.u[k].numpy() * (1.0 + 0.05 * i)
                fleet.set_input(i, u)
                single[i].set_input(u)
        results = fleet.update(batch)
        for (i, t, y), got in zip(batch, results):
            try:
                want = single[i].update(t, y)
            except Rejected as err:
                assert isinstance(got, Rejected) and got.reason == err.reason
                continue
            assert not isinstance(got, Rejected), got
            assert got.event == want.event and got.predicted_steps == want.predicted_steps
            np.testing.assert_allclose(got.xhat, want.xhat, rtol=0, atol=1e-12)
            np.testing.assert_allclose(got.s, want.s, rtol=0, atol=1e-12)
            if design == "riccati":
                np.testing.assert_allclose(got.filtered, want.filtered, rtol=0, atol=1e-12)
    later = fleet.t_last[1] + 10 * dt
    events = {r.event for r in fleet.update([(1, later, traj.y[1, -1].numpy())])}
    assert events == {"gap_predicted"}
    err = np.linalg.norm(fleet.xhat - traj.x[:, -1].numpy(), axis=1)
    assert np.isfinite(err).all()


def test_fleet_of_one_plant_and_refusals():
    cfg, observer = _gain_network("sin_cos_oscillator.yaml")
    with pytest.raises(ValueError, match="at least one plant"):
        FleetObserver(observer, cfg.xhat0, 0)
    fleet = FleetObserver(observer, cfg.xhat0, 1)
    first, bad = fleet.update([(0, 0.0, np.array([1.0])), (0, 0.001, np.array([1.0]))])
    assert first.event == "first" and isinstance(bad, Rejected) and bad.reason == "stamp_too_close"


@pytest.mark.ros
def test_fleet_node_observes_three_namespaced_simulators(tmp_path):
    """
    Check that one fleet_observer_node observes three namespaced simulators.

    Three plant_simulator_node processes in their namespaces with different initial
    states: every plant's estimate converges to its own state.
    """
    import time
    from ros_harness import RosHarness
    plants = ["/plant_a", "/plant_b", "/plant_c"]
    starts = [[1.0, 1.0], [-0.5, 0.8], [0.3, -0.9]]
    # The collector also listens to each measured_output, so that a simulator waiting for
    # two subscribers (the fleet node and the collector) starts only once both matched it.
    topics = [f"{ns}/{t}" for ns in plants
              for t in ("true_state", "estimated_state", "measured_output")]
    # Every history (the nodes' writers and readers, the collector's) holds 10 s of one
    # topic: a clean-clone CI run lost 96 of plant_b's 1201 estimates with 500 (1.7 s), when
    # the collector, which takes nine topics in one Python process, stalled behind.
    ros = RosHarness(tmp_path, topics, reliable=True, depth=3000)
    try:
        config = str(REPO / "config" / "sin_cos_oscillator.yaml")
        reliable = ["-p", "qos.reliability:=reliable", "-p", "qos.depth:=3000"]
        ros.start("fleet_observer_node", "--params-file", config, *reliable,
                  "-p", 'fleet.namespaces:=["/plant_a", "/plant_b", "/plant_c"]')
        ros.spin_until(lambda: all(ros.node.count_publishers(f"{ns}/estimated_state") >= 1
                                   for ns in plants), 30, "the fleet observer's publishers")
        # The plants stepped by Euler (one evaluation a step, not RK4's eight): five
        # processes share two CI cores at 2x real time, and this test is about the fleet's
        # plumbing; the RK4 model's floor against an Euler plant (~1e-2) is below 0.05.
        euler = ["-p", "simulation.integrator:=euler", "-p", "simulation.substeps:=1"]
        for ns, x0 in zip(plants, starts):
            ros.start("plant_simulator_node", "--params-file", config, *reliable, *euler,
                      "-p", "simulation.horizon:=12.0", "-p", "simulator.rate_factor:=2.0",
                      "-p", f"simulation.x0:=[{x0[0]}, {x0[1]}]",
                      "-p", "simulator.wait_for_subscribers:=2",
                      "-p", "simulator.wait_timeout:=30.0",
                      "-r", f"__ns:={ns}", tag=f"sim{ns.replace('/', '_')}")
        for ns in plants:
            assert ros.wait_exit(f"sim{ns.replace('/', '_')}", 60) == 0
        ros.spin_until(lambda: all(ros.node.count(f"{ns}/estimated_state") >= 1150
                                   for ns in plants)
                       or time.monotonic() - ros.node.last_arrival > 2.0, 30, "the last estimates")
        for ns, x0 in zip(plants, starts):
            t, x, xhat = ros.node.aligned(f"{ns}/true_state", f"{ns}/estimated_state")
            assert t.size >= 0.95 * 1201, (ns, t.size)
            assert x[0].tolist() == x0  # each estimate is matched with its own plant
            err = np.linalg.norm(x - xhat, axis=1)
            assert err[0] > 0.3 and err[-50:].max() < 0.05, (ns, err[0], err[-50:].max())
    finally:
        ros.close()


@pytest.mark.ros
def test_two_shards_split_the_fleet_each_plant_observed_by_one(tmp_path):
    """
    Check ``fleet.shard``: two fleet_observer_node processes share four plants over DDS.

    Each plant's topics have exactly one observer, the shard that round robin gives it;
    a shard left without plants refuses to start, saying why.
    """
    from ros_harness import RosHarness
    plants = ["/a", "/b", "/c", "/d"]
    ros = RosHarness(tmp_path, [])
    try:
        config = str(REPO / "config" / "sin_cos_oscillator.yaml")
        listed = ["-p", 'fleet.namespaces:=["/a", "/b", "/c", "/d"]']
        for i in range(2):
            ros.start("fleet_observer_node", "--params-file", config, *listed,
                      "-p", f"fleet.shard:={i}/2", "-r", f"__node:=fleet_observer_{i}",
                      tag=f"shard{i}")
        ros.start("fleet_observer_node", "--params-file", config, *listed,
                  "-p", "fleet.shard:=4/5", "-r", "__node:=fleet_observer_empty", tag="empty")
        assert ros.wait_exit("empty", 60) == 2
        assert "fleet.shard '4/5' has no plant: the fleet has only 4" in ros.log("empty")

        def owners(kind):
            info = (ros.node.get_publishers_info_by_topic if kind == "estimated_state"
                    else ros.node.get_subscriptions_info_by_topic)
            return {ns: sorted(p.node_name for p in info(f"{ns}/{kind}")) for ns in plants}
        want = {"/a": ["fleet_observer_0"], "/b": ["fleet_observer_1"],
                "/c": ["fleet_observer_0"], "/d": ["fleet_observer_1"]}
        ros.spin_until(lambda: owners("estimated_state") == want
                       and owners("measured_output") == want, 60,
                       "each plant's topics on its own shard")
        assert "observing 2 plants ['/a', '/c']" in ros.log("shard0")
        assert "observing 2 plants ['/b', '/d']" in ros.log("shard1")
    finally:
        ros.close()
