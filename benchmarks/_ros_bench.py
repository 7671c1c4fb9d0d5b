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
Shared machinery of the end-to-end benchmarks (``latency.py``, ``soak.py``, ``test_soak.py``).

Process layout (three kinds of process, so that no Python GIL is shared by the sending
and the receiving side):

* the **publisher**, a subprocess of this file (``python _ros_bench.py publish SPEC``):
  sends ``sensor_msgs/JointState`` on ``<ns>/measured_output`` at a fixed wall rate
  (1 kHz), stamped in the sensor's time base ``k * dt``, on a schedule of blocks given
  up front. Its pacing is absolute (``t0 + i / rate``): it sleeps until shortly before
  each deadline (timer slack set to 1 ns) and spins the rest, and writes the
  ``time.monotonic_ns()`` taken just before each ``publish`` into a shared memory-mapped
  table keyed by (target, k);
* the **nodes under test** (``observer_node`` as installed, and/or ``relay_node.py``),
  each in its own namespace;
* this process, the **receiver**: subscribes ``<ns>/estimated_state`` of every target,
  stores the arrival time (``time.monotonic_ns()``, the same system-wide clock) by stamp,
  counts duplicates and non-finite or wrong-sized estimates, records ``/diagnostics``,
  and samples the nodes' resident memory (VmRSS) and CPU time from ``/proc``.

Latency of message k = arrival - publication (ns, same host, CLOCK_MONOTONIC); loss =
published - received (distinct stamps). QoS is reliable on every hop with ``depth``
history (keep last), like the observer with ``-p qos.reliability:=reliable``.

The caller must have confined DDS to loopback with a domain of its own before rclpy
starts (``bench_environment``, or ``test/conftest.py`` in the tests).
"""
from __future__ import annotations

import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence

from _machine import machine  # noqa: F401  (re-exported for latency.py, soak.py)

import numpy as np

REPO = Path(__file__).resolve().parent.parent
RELAY = Path(__file__).resolve().parent / "relay_node.py"
DEFAULT_CONFIG = REPO / "config" / "sin_cos_oscillator.yaml"
CLK_TCK = os.sysconf("SC_CLK_TCK")


def bench_environment(domain_id: Optional[int] = None) -> Dict[str, str]:
    """
    Loopback-only DDS in a domain of this process's own; returns the env for children.

    Sets ``os.environ`` (call it before ``rclpy.init``); ``domain_id`` defaults to the one
    already set (the benchmark scripts set ``1 + pid % 100`` before any import).
    """
    from nn_smo_ros.nodes.collector import ros_environment
    return ros_environment(domain_id)


# ---- the measurement signal -----------------------------------------------------------------
def plant_outputs(config: Path, count: int) -> np.ndarray:
    """
    Return the configured plant's measured output for ``count`` samples from ``simulation.x0``.

    Shape ``(count, m)``; simulated with the configured dt and integrator (system 3: about
    20 µs a sample), so that the observer sees the signal it was trained for.
    """
    import torch
    from nn_smo_ros.config import load_config
    from nn_smo_ros.core.simulation import PlantSimulator

    cfg = load_config(config)
    plant = cfg.plant
    if plant.p:
        raise ValueError(f"{config}: plants with inputs are not supported by this benchmark "
                         "(it publishes measured_output only)")
    sim = PlantSimulator(plant, torch.tensor([cfg.x0], dtype=torch.float64),
                         cfg.dt, cfg.simulation.integrator)
    y = np.empty((count, plant.m))
    with torch.inference_mode():
        for k in range(count):
            y[k] = sim.measure()[0].numpy()
            sim.step(None)
    return y


# ---- nodes under test ---------------------------------------------------------------------
@dataclass
class Target:
    """One node under test, in namespace ``ns``."""

    label: str          # 'observer' or 'relay'
    ns: str             # e.g. '/bench_observer'
    proc: Optional[subprocess.Popen] = None
    log: Optional[Path] = None

    @property
    def input_topic(self) -> str:
        return f"{self.ns}/measured_output"

    @property
    def output_topic(self) -> str:
        return f"{self.ns}/estimated_state"


def node_ros_args(config: Path, ns: str, depth: int) -> List[str]:
    """
    ``--ros-args`` part shared by the observer and the relay.

    The config, the namespace and reliable QoS.
    """
    return ["--params-file", str(config), "-r", f"__ns:={ns}",
            "-p", "qos.reliability:=reliable", "-p", f"qos.depth:={depth}"]


def observer_overrides(run_s: float) -> List[str]:
    """
    Parameters the benchmark's time base needs on ``observer_node`` (beyond the QoS).

    The dropout predictor (``observer.predict_after``, where the node has it) publishes
    open-loop estimates stamped ``last stamp + wall time elapsed`` once no measurement
    came for that long. Here stamps run 10x faster than wall time, so those predictions
    would land on stamps still to be measured (and the observer idles while the relay is
    fed). It is moved beyond the run's length: its timer runs as installed, it never fires.
    """
    from nn_smo_ros.config import PARAMETERS
    if any(p.name == "observer.predict_after" for p in PARAMETERS):
        return ["-p", f"observer.predict_after:={float(math.ceil(run_s + 60.0))}"]
    return []


def start_target(target: Target, config: Path, depth: int, env: Dict[str, str],
                 log_dir: Path, run_s: float = 3600.0) -> None:
    """
    Start the observer (the installed ``observer_node``) or the relay for ``target``.

    ``run_s`` bounds the run's wall length (s), see :func:`observer_overrides`.
    """
    from nn_smo_ros.nodes.collector import start_node

    target.log = log_dir / f"{target.label}.log"
    args = node_ros_args(config, target.ns, depth)
    if target.label == "observer":
        target.proc = start_node("observer_node", args + observer_overrides(run_s), env,
                                 target.log)
    elif target.label == "relay":
        out = open(target.log, "w")
        target.proc = subprocess.Popen([sys.executable, str(RELAY), "--ros-args", *args],
                                       env=env, stdout=out, stderr=subprocess.STDOUT)
    else:
        raise ValueError(f"unknown target '{target.label}' (observer or relay)")


def read_proc(pid: int) -> Optional[Dict[str, float]]:
    """Return VmRSS (MB) and user+system CPU time (s) of a process; None once it has gone."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
        stat = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return None
    rss_kb = next(int(line.split()[1]) for line in status.splitlines()
                  if line.startswith("VmRSS:"))
    fields = stat[stat.rindex(")") + 2:].split()  # after the command name, which may hold spaces
    cpu = (int(fields[11]) + int(fields[12])) / CLK_TCK  # utime, stime (fields 14, 15)
    return {"rss_mb": rss_kb / 1024.0, "cpu_s": cpu}


# ---- the publisher subprocess -----------------------------------------------------------------
def _publisher_main(spec_path: str) -> int:
    """Run a publication schedule (see the module docstring); prints one JSON line of stats."""
    import ctypes
    spec = json.loads(Path(spec_path).read_text())
    # 1 ns timer slack: sleep() then overshoots by ~50 µs instead of ~100 µs, so the final
    # busy-wait before each deadline (CPU the nodes need) can stay short.
    try:
        ctypes.CDLL(None).prctl(29, 1, 0, 0, 0)  # PR_SET_TIMERSLACK
    except (OSError, AttributeError):
        pass
    import rclpy
    from rclpy.context import Context
    from sensor_msgs.msg import JointState
    from nn_smo_ros.nodes.messages import measurement_qos

    context = Context()
    rclpy.init(args=[], context=context)
    node = rclpy.create_node("bench_publisher", context=context)
    qos = measurement_qos("reliable", spec["depth"])
    pubs = [node.create_publisher(JointState, topic, qos) for topic in spec["topics"]]
    deadline = time.monotonic() + spec["wait_timeout_s"]
    while any(p.get_subscription_count() < 1 for p in pubs):
        if time.monotonic() > deadline:
            missing = [t for t, p in zip(spec["topics"], pubs) if p.get_subscription_count() < 1]
            print(json.dumps({"error": f"no subscriber on {missing} within "
                                       f"{spec['wait_timeout_s']} s"}), flush=True)
            return 1
        time.sleep(0.05)
    # Started early (its imports overlap the nodes' start-up); go once the receiver has
    # matched every node's estimate publisher and the signal is written.
    if sys.stdin.readline().strip() != "go":
        return 1
    y = np.load(spec["y_path"])
    pub_ns = np.memmap(spec["pub_path"], dtype=np.int64, mode="r+",
                       shape=(len(spec["topics"]), spec["capacity"]))
    time.sleep(spec["settle_s"])  # let reliable matching complete on the writers' side too

    dt_ns, period_ns = spec["dt_ns"], int(round(1e9 / spec["rate_hz"]))
    spin_ns = int(spec["spin_us"] * 1000)
    msg = JointState()
    msg.name = list(spec["names"])
    blocks = []
    cpu0 = resource.getrusage(resource.RUSAGE_SELF)
    wall0 = time.monotonic()
    for b, block in enumerate(spec["blocks"]):
        if b:
            time.sleep(spec["pause_s"])
        ti, k0, n = block["target"], block["k0"], block["n"]
        pub, table = pubs[ti], pub_ns[ti]
        lateness = np.empty(n, dtype=np.int64)
        t0 = time.monotonic_ns() + 2 * period_ns
        resyncs = 0
        for i in range(n):
            target_ns = t0 + i * period_ns
            now = time.monotonic_ns()
            if target_ns - now > spin_ns:
                time.sleep((target_ns - now - spin_ns) * 1e-9)
            while time.monotonic_ns() < target_ns:
                pass
            k = k0 + i
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * dt_ns, 1_000_000_000)
            msg.position = y[k].tolist()
            t_pub = time.monotonic_ns()
            table[k] = t_pub  # before publish: an estimate for k can never precede its entry
            pub.publish(msg)
            late = t_pub - target_ns
            lateness[i] = late
            if late > 5 * period_ns:
                # More than 5 periods behind (the process was descheduled): restart the
                # schedule here rather than bursting to catch up; counted and reported.
                t0 += late
                resyncs += 1
        t_first, t_last = table[k0], table[k0 + n - 1]
        intervals = np.diff(table[k0:k0 + n]) / 1e3
        blocks.append({
            "target": ti, "kind": block["kind"], "k0": k0, "n": n,
            "achieved_rate_hz": (n - 1) / ((t_last - t_first) * 1e-9) if n > 1 else float("nan"),
            "interval_us_p50": float(np.median(intervals)) if n > 1 else float("nan"),
            "interval_us_p99": float(np.percentile(intervals, 99)) if n > 1 else float("nan"),
            "interval_us_max": float(intervals.max()) if n > 1 else float("nan"),
            "late_us_p99": float(np.percentile(lateness, 99) / 1e3),
            "late_us_max": float(lateness.max() / 1e3),
            "resyncs": resyncs,
        })
    pub_ns.flush()
    cpu1 = resource.getrusage(resource.RUSAGE_SELF)
    wall = time.monotonic() - wall0
    cpu = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
    print(json.dumps({"blocks": blocks, "cpu_s": cpu, "wall_s": wall,
                      "cpu_fraction_of_one_core": cpu / wall}), flush=True)
    node.destroy_node()
    rclpy.shutdown(context=context)
    return 0


# ---- the receiver ---------------------------------------------------------------------------
@dataclass
class Received:
    """What arrived on one target's ``estimated_state``."""

    arrival_ns: np.ndarray                 # by k; 0 = not (yet) received
    duplicates: int = 0
    out_of_range: int = 0
    unsolicited: int = 0                   # stamped k before measurement k was published
    bad: int = 0                           # non-finite or wrong-sized estimates
    bad_examples: List[str] = field(default_factory=list)
    last_values: List[float] = field(default_factory=list)


def make_executor(context):
    """
    Return the receiver's executor: rclpy's EventsExecutor (C++ event queue) where available.

    It costs this process about 0.1 of a core at 1 kHz against 0.25 for a
    SingleThreadedExecutor (measured here), CPU the nodes under test need on a 2-core
    machine. ``NN_SMO_BENCH_EXECUTOR=single`` picks the SingleThreadedExecutor.
    """
    from rclpy.executors import SingleThreadedExecutor
    if os.environ.get("NN_SMO_BENCH_EXECUTOR", "events") == "events":
        try:
            from rclpy.experimental import EventsExecutor
            return EventsExecutor(context=context)
        except ImportError:
            pass
    return SingleThreadedExecutor(context=context)


class Receiver:
    """A node in its own rclpy context subscribing the targets' estimates and /diagnostics."""

    def __init__(self, targets: Sequence[Target], pub_ns: np.ndarray, dt_ns: int, n_states: int,
                 depth: int) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.context import Context
        from sensor_msgs.msg import JointState
        from nn_smo_ros.nodes.messages import estimate_qos

        self.context = Context()
        rclpy.init(args=[], context=self.context)
        self.node = rclpy.create_node("bench_receiver", context=self.context)
        self.executor = make_executor(self.context)
        self.executor.add_node(self.node)
        self.dt_ns, self.n_states = dt_ns, n_states
        self.last_arrival = time.monotonic()
        self.received: Dict[str, Received] = {}
        self.subscriptions = {}
        for i, t in enumerate(targets):
            rec = Received(arrival_ns=np.zeros(pub_ns.shape[1], dtype=np.int64))
            self.received[t.label] = rec
            self.subscriptions[t.label] = self.node.create_subscription(
                JointState, t.output_topic, self._callback(rec, pub_ns[i]), estimate_qos(depth))
        #: (monotonic ns at arrival, {key: value}) of every /diagnostics status
        self.diagnostics: List[tuple] = []
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 50)

    def _callback(self, rec: Received, published: np.ndarray):
        arrival, dt_ns, n = rec.arrival_ns, self.dt_ns, self.n_states
        size = arrival.shape[0]

        def on_estimate(msg) -> None:
            now = time.monotonic_ns()  # first thing: the arrival time
            st = msg.header.stamp
            k = (st.sec * 1_000_000_000 + st.nanosec + dt_ns // 2) // dt_ns
            if not 0 <= k < size:
                rec.out_of_range += 1
                return
            if not published[k]:
                # Not an answer to a measurement: nothing stamped k was sent yet (the
                # observer's open-loop dropout prediction, say). Counted, not timed.
                rec.unsolicited += 1
                return
            if arrival[k]:
                rec.duplicates += 1
                return
            arrival[k] = now
            self.last_arrival = time.monotonic()
            values = msg.position
            if len(values) != n or not all(math.isfinite(v) for v in values):
                rec.bad += 1
                if len(rec.bad_examples) < 5:
                    rec.bad_examples.append(f"k={k}: {list(values)}")
            rec.last_values = list(values)
        return on_estimate

    def _on_diagnostics(self, msg) -> None:
        now = time.monotonic_ns()
        for status in msg.status:
            self.diagnostics.append((now, {"name": status.name, "level": int.from_bytes(
                status.level, "little") if isinstance(status.level, bytes) else int(status.level),
                **{kv.key: kv.value for kv in status.values}}))

    def wait_for_publishers(self, targets: Sequence[Target], timeout: float) -> None:
        """Spin until every target's estimate publisher is matched (or a node exited)."""
        deadline = time.monotonic() + timeout
        for t in targets:
            while self.subscriptions[t.label].get_publisher_count() < 1:
                if t.proc is not None and t.proc.poll() is not None:
                    raise RuntimeError(f"{t.label} exited with status {t.proc.returncode} before "
                                       f"publishing; its log:\n{_tail(t.log)}")
                if time.monotonic() > deadline:
                    raise RuntimeError(f"{t.label}: no publisher on {t.output_topic} within "
                                       f"{timeout} s; its log:\n{_tail(t.log)}")
                self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        import rclpy
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def _tail(path: Optional[Path], lines: int = 30) -> str:
    if path is None or not path.exists():
        return "(no log)"
    return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])


# ---- one run ----------------------------------------------------------------------------------
@dataclass
class Run:
    """Everything a run measured; analysed by the callers."""

    targets: List[Target]
    blocks: List[dict]                      # the schedule, with the publisher's stats merged in
    pub_ns: np.ndarray                      # (targets, capacity), 0 = not published
    received: Dict[str, Received]
    diagnostics: List[tuple]
    samples: Dict[str, List[dict]]          # per target: {"t_ns", "rss_mb", "cpu_s"}
    publisher: dict
    receiver_cpu_fraction: float
    exits: Dict[str, Optional[int]]         # None = still running at the end (good)
    wall_s: float
    y: np.ndarray
    receiver_executor: str = ""
    logs: Dict[str, str] = field(default_factory=dict)  # each node's log (start-up line first)


def run(config: Path, labels: Sequence[str], blocks: Sequence[dict], *, rate_hz: float = 1000.0,
        depth: int = 1000, env: Optional[Dict[str, str]] = None, sample_period_s: float = 2.0,
        pause_s: float = 0.5, spin_us: float = 80.0, startup_timeout_s: float = 60.0,
        drain_s: float = 3.0, log_dir: Optional[Path] = None,
        progress: Optional[Callable[[float, "Receiver", Dict[str, List[dict]]], None]] = None,
        progress_period_s: float = 0.0) -> Run:
    """
    Start the nodes for ``labels``, publish ``blocks``, receive, sample, stop everything.

    ``blocks``: ``{"target": index into labels, "n": messages, "kind": "warmup"|"measure"}``
    in order; each target's stamps continue from block to block (k = 0, 1, ...), so the
    observer sees one uninterrupted series with wall pauses of ``pause_s`` between blocks.
    ``progress(t_s, receiver, samples)`` is called every ``progress_period_s`` of wall time.
    """
    from nn_smo_ros.config import load_config
    from nn_smo_ros.nodes.collector import stop_node

    env = env if env is not None else bench_environment()
    cfg = load_config(config)
    plant = cfg.plant
    dt_ns = int(round(cfg.dt * 1e9))
    # Stamps per target, continuing across that target's blocks.
    next_k = [0] * len(labels)
    schedule = []
    for b in blocks:
        schedule.append({**b, "k0": next_k[b["target"]]})
        next_k[b["target"]] += b["n"]
    capacity = max(next_k)

    tmp = tempfile.TemporaryDirectory(prefix="nn_smo_bench_")
    work = Path(tmp.name)
    log_dir = Path(log_dir) if log_dir else work
    log_dir.mkdir(parents=True, exist_ok=True)
    targets = [Target(label, f"/bench_{label}") for label in labels]
    receiver = None
    pub_proc = None
    pub_log = None
    try:
        run_s = capacity * len(targets) / rate_hz + len(schedule) * pause_s + drain_s
        for t in targets:
            start_target(t, config, depth, env, log_dir, run_s)
        # The publication table, shared with the publisher (it writes, we read).
        pub_ns = np.memmap(work / "pub_ns.bin", dtype=np.int64, mode="w+",
                           shape=(len(targets), capacity))
        pub_ns.flush()  # zero-filled: 0 = not published
        receiver = Receiver(targets, pub_ns, dt_ns, plant.n, depth)
        spec = {"topics": [t.input_topic for t in targets], "names": list(plant.output_names),
                "dt_ns": dt_ns, "rate_hz": rate_hz, "depth": depth, "capacity": capacity,
                "y_path": str(work / "y.npy"), "pub_path": str(work / "pub_ns.bin"),
                "blocks": schedule, "pause_s": pause_s, "spin_us": spin_us,
                "wait_timeout_s": startup_timeout_s, "settle_s": 0.5}
        (work / "spec.json").write_text(json.dumps(spec))
        pub_log = open(log_dir / "publisher.log", "w")
        # Started now so that its start-up overlaps the nodes'; it waits for "go".
        pub_proc = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), "publish",
                                     str(work / "spec.json")], env=env, stdin=subprocess.PIPE,
                                    stdout=subprocess.PIPE, stderr=pub_log, text=True)
        y = plant_outputs(config, capacity)  # meanwhile: the signal to send
        np.save(work / "y.npy", y)
        receiver.wait_for_publishers(targets, startup_timeout_s)
        if pub_proc.poll() is not None:
            raise RuntimeError(f"the publisher exited early (status {pub_proc.returncode}): "
                               f"{pub_proc.stdout.read()}\n{_tail(log_dir / 'publisher.log')}")
        pub_proc.stdin.write("go\n")
        pub_proc.stdin.close()

        samples: Dict[str, List[dict]] = {t.label: [] for t in targets}
        exits: Dict[str, Optional[int]] = {}
        wall0 = time.monotonic()
        cpu0 = resource.getrusage(resource.RUSAGE_SELF)
        next_sample = next_progress = wall0

        def sample() -> None:
            now_ns = time.monotonic_ns()
            for t in targets:
                info = read_proc(t.proc.pid) if t.proc.poll() is None else None
                if info is not None:
                    samples[t.label].append({"t_ns": now_ns, **info})

        def spin_while(cond: Callable[[], bool]) -> None:
            nonlocal next_sample, next_progress
            while cond():
                receiver.executor.spin_once(timeout_sec=0.02)
                now = time.monotonic()
                if now >= next_sample:
                    sample()
                    next_sample += sample_period_s
                if progress is not None and progress_period_s > 0 and now >= next_progress:
                    if next_progress > wall0:
                        progress(now - wall0, receiver, samples)
                    next_progress += progress_period_s

        spin_while(lambda: pub_proc.poll() is None)
        published = [int((pub_ns[i] != 0).sum()) for i in range(len(targets))]

        def draining() -> bool:
            # Until everything is in, or nothing came for 1 s, or drain_s is over.
            if time.monotonic() > drain_end or time.monotonic() - receiver.last_arrival > 1.0:
                return False
            return any(int((receiver.received[t.label].arrival_ns != 0).sum()) < published[i]
                       for i, t in enumerate(targets))
        drain_end = time.monotonic() + drain_s
        spin_while(draining)
        sample()
        cpu1 = resource.getrusage(resource.RUSAGE_SELF)
        wall = time.monotonic() - wall0
        out = pub_proc.stdout.read()  # it has exited: all its output is there
        lines = [line for line in out.splitlines() if line.startswith("{")]
        publisher = json.loads(lines[-1]) if lines else {"error": "no output"}
        if pub_proc.returncode != 0 or "error" in publisher:
            raise RuntimeError(f"the publisher failed ({publisher.get('error', '')}, exit "
                               f"{pub_proc.returncode}); its log:\n"
                               f"{_tail(log_dir / 'publisher.log')}"
                               + "".join(f"\n--- {t.label} ---\n{_tail(t.log)}" for t in targets))
        for b, stats in zip(schedule, publisher["blocks"]):
            b.update({k: v for k, v in stats.items() if k not in b})
        for t in targets:
            exits[t.label] = t.proc.poll()
        return Run(targets=targets, blocks=schedule, pub_ns=np.array(pub_ns),
                   received=receiver.received, diagnostics=list(receiver.diagnostics),
                   samples=samples, publisher=publisher,
                   receiver_cpu_fraction=((cpu1.ru_utime - cpu0.ru_utime)
                                          + (cpu1.ru_stime - cpu0.ru_stime)) / wall,
                   exits=exits, wall_s=wall, y=y,
                   receiver_executor=type(receiver.executor).__name__,
                   logs={t.label: t.log.read_text(errors="replace") for t in targets})
    finally:
        if pub_proc is not None and pub_proc.poll() is None:
            pub_proc.kill()
            pub_proc.wait()
        if pub_log is not None:
            pub_log.close()
        for t in targets:
            if t.proc is not None:
                stop_node(t.proc)
        if receiver is not None:
            receiver.close()
        tmp.cleanup()


# ---- analysis ---------------------------------------------------------------------------------
def latency_stats(latency_ns: np.ndarray) -> Dict[str, float]:
    """p50 / p99 / p99.9 / max / mean in ms of received messages' latencies (ns)."""
    if latency_ns.size == 0:
        return {"count": 0, **{k: float("nan") for k in
                               ("p50_ms", "p99_ms", "p999_ms", "max_ms", "mean_ms")}}
    ms = latency_ns / 1e6
    return {"count": int(ms.size), "p50_ms": float(np.median(ms)),
            "p99_ms": float(np.percentile(ms, 99)), "p999_ms": float(np.percentile(ms, 99.9)),
            "max_ms": float(ms.max()), "mean_ms": float(ms.mean())}


def target_figures(r: Run, index: int, kinds: Sequence[str] = ("measure",),
                   t_range_ns: Optional[tuple] = None) -> dict:
    """
    Return the published, received, lost and latency figures of one target.

    Over its blocks of ``kinds`` (optionally only messages published in ``[t_range_ns)`` of
    the monotonic clock).
    """
    label = r.targets[index].label
    mask = np.zeros(r.pub_ns.shape[1], dtype=bool)
    for b in r.blocks:
        if b["target"] == index and b["kind"] in kinds:
            mask[b["k0"]:b["k0"] + b["n"]] = True
    pub = r.pub_ns[index]
    arr = r.received[label].arrival_ns
    mask &= pub != 0
    if t_range_ns is not None:
        mask &= (pub >= t_range_ns[0]) & (pub < t_range_ns[1])
    got = mask & (arr != 0)
    return {"published": int(mask.sum()), "received": int(got.sum()),
            "lost": int(mask.sum() - got.sum()), **latency_stats(arr[got] - pub[got])}


def diagnostics_series(r: Run, t0_ns: int) -> List[dict]:
    """
    Return the observer's /diagnostics over time.

    t (s from ``t0_ns``), tick cost (µs), rate, events.
    """
    out = []
    for t_ns, d in r.diagnostics:
        if "tick_compute_us_median" not in d:
            continue
        try:
            entry = {"t_s": (t_ns - t0_ns) / 1e9,
                     "tick_us_median": float(d["tick_compute_us_median"]),
                     "tick_us_p99": float(d["tick_compute_us_p99"]),
                     "tick_us_max": float(d["tick_compute_us_max"]),
                     "update_rate_hz": float(d["update_rate_hz"]),
                     "accepted": int(d["accepted"]),
                     "rejected_total": int(d.get("rejected_total", 0)),
                     "events": {k[6:]: int(v) for k, v in d.items() if k.startswith("event.")}}
        except (KeyError, ValueError):
            continue
        out.append(entry)
    return out


def startup_line(log: str) -> str:
    """Return the node's 'observing ...' / 'relaying ...' log line (mode, model, step backend)."""
    return next((line for line in log.splitlines()
                 if "observing " in line or "relaying " in line), "")


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "publish":
        sys.exit(_publisher_main(sys.argv[2]))
    print("usage: _ros_bench.py publish SPEC.json (started by latency.py / soak.py)",
          file=sys.stderr)
    sys.exit(2)


# ---- the soak ---------------------------------------------------------------------------------
def _median(values) -> float:
    return float(np.median(values)) if len(values) else float("nan")


def soak(config: Path = DEFAULT_CONFIG, duration_s: float = 600.0, window_s: float = 60.0,
         warmup_s: float = 10.0, rate_hz: float = 1000.0, depth: int = 1000,
         sample_period_s: float = 2.0, env: Optional[Dict[str, str]] = None,
         log_dir: Optional[Path] = None, verbose: bool = True) -> dict:
    """
    Feed ``observer_node`` at ``rate_hz`` for ``duration_s``; per-window figures and drift.

    Windows of ``window_s`` (by publication time from the first message): published,
    received, lost, end-to-end latency, the observer's /diagnostics tick cost (medians of
    the reported median and p99 over the last 2000 ticks, published every second), its
    VmRSS and CPU share. Drift: tick cost in the last window over the one in
    ``[warmup_s, warmup_s + window_s)``; memory: VmRSS growth from the first sample at or
    after ``warmup_s`` to the last one, and that first-to-last slope in MB/min.
    """
    info = machine()  # before the run: the load average it started under
    n = int(round(duration_s * rate_hz))

    def progress(t_s, receiver, samples) -> None:  # a live line per window
        rec = receiver.received["observer"]
        s = samples["observer"][-1] if samples["observer"] else {"rss_mb": float("nan")}
        diag = [d for _, d in receiver.diagnostics if "tick_compute_us_median" in d]
        tick = diag[-1]["tick_compute_us_median"] if diag else "?"
        print(f"  t = {t_s:6.0f} s (wall): {int((rec.arrival_ns != 0).sum()):8d} estimates, "
              f"RSS {s['rss_mb']:.1f} MB, tick median {tick} µs", flush=True)
    r = run(config, ["observer"], [{"target": 0, "n": n, "kind": "measure"}], rate_hz=rate_hz,
            depth=depth, env=env, sample_period_s=sample_period_s, log_dir=log_dir,
            progress=progress if verbose else None,
            progress_period_s=window_s if verbose else 0.0)
    info["load_average_at_end"] = list(os.getloadavg())
    pub = r.pub_ns[0]
    t0 = int(pub[0])
    diag = diagnostics_series(r, t0)
    samples = [{"t_s": (s["t_ns"] - t0) / 1e9, "rss_mb": s["rss_mb"], "cpu_s": s["cpu_s"]}
               for s in r.samples["observer"]]
    edges = list(np.arange(0.0, duration_s, window_s)) + [duration_s]
    windows = []
    for a, b in zip(edges[:-1], edges[1:]):
        last = b >= duration_s
        hi = float("inf") if last else b  # the last window keeps the last message's tail
        f = target_figures(r, 0, t_range_ns=(t0 + int(a * 1e9),
                                             int(pub.max()) + 1 if last else t0 + int(b * 1e9)))
        d = [x for x in diag if a <= x["t_s"] < hi]
        s = [x for x in samples if a <= x["t_s"] < hi]
        cpu = ((s[-1]["cpu_s"] - s[0]["cpu_s"]) / (s[-1]["t_s"] - s[0]["t_s"])
               if len(s) > 1 and s[-1]["t_s"] > s[0]["t_s"] else float("nan"))
        windows.append({"t_start_s": float(a), "t_end_s": float(b), **f,
                        "tick_us_median": _median([x["tick_us_median"] for x in d]),
                        "tick_us_p99": _median([x["tick_us_p99"] for x in d]),
                        "diagnostics": len(d),
                        "rss_mb_end": s[-1]["rss_mb"] if s else float("nan"),
                        "observer_cpu_fraction": cpu})
    ref = [x for x in diag if warmup_s <= x["t_s"] < warmup_s + window_s]
    fin = [x for x in diag if duration_s - window_s <= x["t_s"]]
    ref_tick, fin_tick = _median([x["tick_us_median"] for x in ref]), _median(
        [x["tick_us_median"] for x in fin])
    after = [x for x in samples if x["t_s"] >= warmup_s]
    if len(after) >= 2:
        span_min = (after[-1]["t_s"] - after[0]["t_s"]) / 60.0
        growth = after[-1]["rss_mb"] - after[0]["rss_mb"]
        ts = np.array([x["t_s"] for x in after]) / 60.0
        rss = np.array([x["rss_mb"] for x in after])
        memory = {"rss_mb_at_warmup": after[0]["rss_mb"], "t_warmup_sample_s": after[0]["t_s"],
                  "rss_mb_end": after[-1]["rss_mb"], "t_end_sample_s": after[-1]["t_s"],
                  "rss_mb_max": float(rss.max()),
                  "growth_mb": growth, "slope_mb_per_min_first_to_last": growth / span_min,
                  "slope_mb_per_min_least_squares": float(np.polyfit(ts, rss, 1)[0])}
    else:
        memory = {"growth_mb": float("nan"), "slope_mb_per_min_first_to_last": float("nan"),
                  "error": f"fewer than two memory samples after t = {warmup_s} s"}
    overall = target_figures(r, 0)
    rec = r.received["observer"]
    block = r.blocks[0]
    return {
        "benchmark": "soak: observer_node fed at a fixed rate",
        "config": Path(config).name, "duration_s": duration_s, "window_s": window_s,
        "warmup_s": warmup_s, "rate_hz": rate_hz,
        "qos": f"reliable, keep last {depth}, volatile (all hops)",
        "layout": "publisher subprocess -> observer_node -> receiver (benchmark process)",
        "receiver_executor": r.receiver_executor,
        "overall": {**overall, "duplicates": rec.duplicates, "bad_estimates": rec.bad,
                    "bad_examples": rec.bad_examples, "out_of_range": rec.out_of_range,
                    "unsolicited": rec.unsolicited,
                    "last_estimate": rec.last_values},
        "observer_exit_status_at_end": r.exits["observer"],  # None: still running (good)
        "publisher": {"achieved_rate_hz": block["achieved_rate_hz"],
                      "interval_us_p50": block["interval_us_p50"],
                      "interval_us_p99": block["interval_us_p99"],
                      "interval_us_max": block["interval_us_max"],
                      "resyncs": block["resyncs"],
                      "cpu_fraction_of_one_core": r.publisher["cpu_fraction_of_one_core"]},
        "receiver_cpu_fraction_of_one_core": r.receiver_cpu_fraction,
        "tick_drift": {"reference_window_s": [warmup_s, warmup_s + window_s],
                       "final_window_s": [duration_s - window_s, duration_s],
                       "reference_tick_us_median": ref_tick, "final_tick_us_median": fin_tick,
                       "ratio_final_over_reference": (fin_tick / ref_tick if ref_tick
                                                      else float("nan"))},
        "memory": memory,
        "observer_startup": startup_line(r.logs.get("observer", "")),
        "last_diagnostics": diag[-1] if diag else None,
        "windows": windows,
        "series": {"diagnostics": diag, "memory": samples},
        "machine": info,
        "wall_s": r.wall_s,
    }
