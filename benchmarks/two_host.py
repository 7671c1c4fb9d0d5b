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
Two hosts: the plant (sensor side) and the observer in two network namespaces.

Sensors and estimator usually sit on different machines. This benchmark runs
``plant_simulator_node`` in network namespace A and ``observer_node`` in namespace B, joined
by one veth pair with private addresses (``10.x.y.1/30`` in A, ``10.x.y.2/30`` in B, derived
from this process's id) and nothing else: each namespace has only ``lo`` and its veth end
and no route beyond the /30, so no DDS packet can reach a real network. Every process gets
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, ``ROS_STATIC_PEERS=<the other side's address>``
(Jazzy contacts static peers in addition to the automatic range), a ``ROS_DOMAIN_ID`` of
the run's own and ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4`` (otherwise Fast DDS would use shared
memory between processes of one host and bypass the link). This process never starts rclpy;
all DDS participants live in the two namespaces.

Phases, in one run, after a warm-up in which the estimate converges from ``xhat0``:

1. ``baseline``: clean link;
2. ``delay``: 20 ms one-way delay on A's egress (sensor -> estimator);
3. ``loss``: 5 % random loss on A's egress;
4. ``outage``: the link down for 2 s (``ip link set ... down``, then ``up``);
5. ``recovery``: clean link again; the time for the error to fall back below the
   tolerance is measured here.

Impairments use ``tc qdisc ... netem`` where the kernel has it. Where it does not (the
project's VM kernel is built without ``CONFIG_NET_SCH_NETEM``) they are emulated with what
that kernel has, and the JSON says which was used: the loss by a classic-BPF ``tc`` filter
on A's egress that drops a packet when a kernel random number falls below the loss
fraction; the delay by redirecting A's egress into a TAP device read by
``benchmarks/_netns_delay.py``, which sends every frame out on the veth
``--delay-ms`` later (never earlier) with a qdisc-bypassing packet socket.

Measured per phase (wall-clock times; both namespaces share the host's clock):

* publication time of each measurement: its arrival at a collector in A
  (``benchmarks/_netns_collector.py``, local loopback, ~0.1 ms after publication);
* estimate latency: arrival of ``estimated_state`` with the same header stamp at a
  collector in B minus that publication time (network + observer + local delivery);
  link latency: arrival of the measurement itself at the collector in B minus the same;
* message loss: published measurements without an estimate (and without a copy at B);
* accuracy: ``||x - xhat||`` with the true state received in B (stamps B never got, e.g.
  in the outage, from A's copy of the same messages), aligned by stamp;
* the veth and loopback byte/packet counters (``ip -s link``) before and after each
  phase: the check that the traffic really crossed the link;
* what the observer does during the outage: estimates arriving in B, and ``/diagnostics``
  (level, message, values) received in B.

    sudo .venv/bin/python benchmarks/two_host.py [--phase-seconds 15] [--out docs/benchmarks]

(or as root). Prints a table and writes ``two_host.json.gz`` and ``two_host.png`` to ``--out``.
The namespaces, the veth and every child process are removed at the end, also on failure,
Ctrl-C or SIGTERM; stale namespaces of an earlier run whose process is gone are removed
at the start. ``--check`` only tells whether this machine can run it (exit status 0 or 1).
"""
from __future__ import annotations

import argparse
import atexit
import json
import os
import platform
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from importlib import metadata
from pathlib import Path
from typing import Callable, Dict, List, Optional, Tuple

import numpy as np

from nn_smo_ros.results_file import dump_json

REPO = Path(__file__).resolve().parent.parent
HERE = Path(__file__).resolve().parent
PREFIX = "nnsmo"
NS_PATTERN = re.compile(rf"^{PREFIX}(\d+)[ab]$")
ROOT_HINT = "needs root for ip netns; run as root (sudo .venv/bin/python benchmarks/two_host.py)"
# Classic BPF for the emulated loss: A = random u32; A >= threshold ? pass : drop.
# (ld rand = BPF_LD|W|ABS at SKF_AD_OFF + SKF_AD_RANDOM; returns are tc action codes.)
BPF_LOSS = "4,32 0 0 4294963256,53 1 0 {threshold},6 0 0 2,6 0 0 0"
LOSS_PREF, DELAY_PREF = 20, 10  # tc filter priorities on A's egress (emulation)


class BenchError(RuntimeError):
    """A failure with a message meant for the user."""


class Interrupted(BaseException):
    """SIGINT/SIGTERM/SIGHUP: unwind through the ``finally`` that tears down."""


# ---- small helpers ---------------------------------------------------------------------
def run(cmd: List[str], check: bool = True, timeout: float = 30.0) -> str:
    """Run an ``ip``/``tc`` command; returns stdout, or raises :class:`BenchError`."""
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    if check and proc.returncode != 0:
        raise BenchError(f"`{' '.join(cmd)}` failed ({proc.returncode}): "
                         f"{proc.stderr.strip() or proc.stdout.strip()}")
    return proc.stdout


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def list_namespaces() -> List[str]:
    out = run(["ip", "netns", "list"], check=False)
    return [line.split()[0] for line in out.splitlines() if line.strip()]


def executable(name: str) -> List[str]:
    """
    Return the command of a node: its console script beside this interpreter, else ``python -m``.

    The package falls back the same way.
    """
    script = Path(sys.executable).parent / name
    if script.exists():
        return [str(script)]
    module = {"observer_node": "nn_smo_ros.nodes.observer",
              "plant_simulator_node": "nn_smo_ros.nodes.plant_simulator",
              "fleet_observer_node": "nn_smo_ros.nodes.fleet_observer"}[name]
    return [sys.executable, "-m", module]


def preflight() -> Optional[str]:
    """Why this machine cannot run the benchmark, or None if it can."""
    if os.geteuid() != 0:
        return ROOT_HINT
    for tool in ("ip", "tc"):
        if shutil.which(tool) is None:
            return f"needs '{tool}' (iproute2) on PATH"
    probe = f"{PREFIX}{os.getpid()}a"
    try:
        run(["ip", "netns", "add", probe])
        run(["ip", "-n", probe, "link", "add", "probe0", "type", "veth", "peer", "name", "probe1"])
    except BenchError as err:
        return f"ip netns is not usable here ({err}); needs root with CAP_SYS_ADMIN/CAP_NET_ADMIN"
    finally:
        run(["ip", "netns", "del", probe], check=False)
    return None


def cleanup_stale() -> List[str]:
    """
    Remove namespaces of this benchmark whose creating process no longer exists.

    Their processes (an earlier run killed hard) are ended first, by id, so that the
    namespace really goes away. Returns the names removed.
    """
    removed = []
    for ns in list_namespaces():
        m = NS_PATTERN.match(ns)
        if not m or int(m.group(1)) == os.getpid() or pid_alive(int(m.group(1))):
            continue
        for pid in run(["ip", "netns", "pids", ns], check=False).split():
            try:
                os.kill(int(pid), signal.SIGKILL)
            except (ProcessLookupError, ValueError):
                pass
        run(["ip", "netns", "del", ns], check=False)
        removed.append(ns)
    return removed


def config_dt(config: str) -> Optional[float]:
    """``simulation.dt`` (s) of a ROS parameter file, from its ``/**`` section."""
    import yaml
    try:
        doc = yaml.safe_load((REPO / config).read_text())
        return float(doc["/**"]["ros__parameters"]["simulation"]["dt"])
    except (OSError, KeyError, TypeError, ValueError):
        return None


def percentiles(values_ms: List[float]) -> Dict[str, Optional[float]]:
    if not values_ms:
        return {"n": 0, "min": None, "p50": None, "p99": None, "max": None}
    a = np.asarray(values_ms)
    return {"n": int(a.size), "min": float(a.min()), "p50": float(np.percentile(a, 50)),
            "p99": float(np.percentile(a, 99)), "max": float(a.max())}


def version(dist: str) -> str:
    for name in (f"ros-{dist}", dist):  # the ROS wheels are named ros-*
        try:
            return metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return "unknown"


# ---- the two namespaces ----------------------------------------------------------------
class TwoHost:
    """
    Two namespaces joined by a veth pair, the processes in them, the impairments.

    ``teardown()`` is idempotent and is called from ``finally``, from the signal handlers'
    unwinding and from ``atexit``.
    """

    def __init__(self, workdir: Path, impairment: str) -> None:
        pid = os.getpid()
        self.ns_a, self.ns_b = f"{PREFIX}{pid}a", f"{PREFIX}{pid}b"
        self.veth_a, self.veth_b = f"{PREFIX}{pid}va", f"{PREFIX}{pid}vb"
        self.tap = f"{PREFIX}{pid}t"
        # A /30 of 10.0.0.0/8 of this run's own (private, and seen only inside the namespaces).
        net = f"10.{(pid >> 14) % 256}.{(pid >> 6) % 256}.{(pid % 64) * 4}"
        base = net.rsplit(".", 1)
        self.addr_a, self.addr_b = (f"{base[0]}.{int(base[1]) + 1}",
                                    f"{base[0]}.{int(base[1]) + 2}")
        self.domain_id = 1 + pid % 100
        self.workdir = workdir
        self.requested_impairment = impairment
        self.impairment = ""  # 'netem' or 'emulated', decided in setup()
        self.procs: Dict[str, subprocess.Popen] = {}
        self.logs: Dict[str, Path] = {}
        self.delay_proc: Optional[subprocess.Popen] = None
        self.torn_down = False
        self.created = False

    # ---- set-up / tear-down --------------------------------------------------------------
    def setup(self) -> dict:
        """Create the namespaces and the link; returns the isolation check (raises if not)."""
        self.created = True
        for ns in (self.ns_a, self.ns_b):
            run(["ip", "netns", "add", ns])
            # No IPv6 in the namespaces: the link then carries only the IPv4 DDS traffic
            # (and ARP), which keeps the byte counters readable.
            run(["ip", "netns", "exec", ns, "sh", "-c",
                 "for f in all default; do echo 1 > /proc/sys/net/ipv6/conf/$f/disable_ipv6; "
                 "done 2>/dev/null; true"], check=False)
        # Created directly inside the namespaces: the veth never exists in the root one.
        run(["ip", "link", "add", self.veth_a, "netns", self.ns_a, "type", "veth",
             "peer", "name", self.veth_b, "netns", self.ns_b])
        for ns, dev, addr in ((self.ns_a, self.veth_a, self.addr_a),
                              (self.ns_b, self.veth_b, self.addr_b)):
            run(["ip", "-n", ns, "addr", "add", f"{addr}/30", "dev", dev])
            run(["ip", "-n", ns, "link", "set", "lo", "up"])
            run(["ip", "-n", ns, "link", "set", dev, "up"])
        isolation = self.isolation_check()
        self.impairment = self._choose_impairment()
        return isolation

    def isolation_check(self) -> dict:
        """Each namespace: only lo and its veth, no route beyond the /30 (else raise)."""
        report = {}
        for ns, dev in ((self.ns_a, self.veth_a), (self.ns_b, self.veth_b)):
            links = sorted(link["ifname"] for link in
                           json.loads(run(["ip", "-n", ns, "-j", "link", "show"]) or "[]"))
            routes = json.loads(run(["ip", "-n", ns, "-j", "route", "show", "table", "all"])
                                or "[]")
            routes6 = json.loads(run(["ip", "-n", ns, "-6", "-j", "route", "show", "table", "all"],
                                     check=False) or "[]")
            summary = sorted(f"{r.get('type', 'unicast')} {r['dst']} dev {r.get('dev', '?')}"
                             for r in routes + routes6)
            if links != sorted(["lo", dev]):
                raise BenchError(f"namespace {ns} has unexpected interfaces {links}")
            if any(r["dst"] == "default" for r in routes + routes6):
                raise BenchError(f"namespace {ns} has a default route: {summary}")
            addrs = sorted(f"{a['local']}/{a['prefixlen']}" for link in
                           json.loads(run(["ip", "-n", ns, "-j", "addr", "show"]) or "[]")
                           for a in link.get("addr_info", []))
            report[ns] = {"links": links, "addresses": addrs, "routes": summary}
        return report

    def _choose_impairment(self) -> str:
        if self.requested_impairment in ("auto", "netem"):
            run(["ip", "netns", "exec", self.ns_a, "tc", "qdisc", "add", "dev",
                 self.veth_a, "root", "netem", "delay", "0ms"], check=False)
            has_netem = "netem" in run(["ip", "netns", "exec", self.ns_a, "tc", "qdisc", "show",
                                        "dev", self.veth_a], check=False)
            if has_netem:
                run(["ip", "netns", "exec", self.ns_a, "tc", "qdisc", "del", "dev", self.veth_a,
                     "root"])
                return "netem"
            if self.requested_impairment == "netem":
                raise BenchError("this kernel has no netem qdisc (CONFIG_NET_SCH_NETEM); "
                                 "use --impairment emulated (or auto)")
        # Emulation: a clsact qdisc gives A's veth an egress hook for tc filters.
        self.tc("qdisc", "add", "dev", self.veth_a, "clsact")
        return "emulated"

    def teardown(self) -> dict:
        """Stop every child (SIGINT, then SIGKILL), delete both namespaces; idempotent."""
        if self.torn_down:
            return {}
        self.torn_down = True
        for name, proc in list(self.procs.items()):
            self._stop(proc, 1.0 if name.startswith("delay") else 5.0)
        left = []
        if self.created:
            for ns in (self.ns_a, self.ns_b):
                # Anything still inside (a child of a child) is ours: end it by id.
                for pid in run(["ip", "netns", "pids", ns], check=False).split():
                    try:
                        os.kill(int(pid), signal.SIGKILL)
                    except (ProcessLookupError, ValueError):
                        pass
                run(["ip", "netns", "del", ns], check=False)  # takes the veth (and TAP) with it
            present = set(list_namespaces())
            left = [ns for ns in (self.ns_a, self.ns_b) if ns in present]
            links = run(["ip", "-o", "link", "show"], check=False)
            left += [dev for dev in (self.veth_a, self.veth_b, self.tap) if f" {dev}" in links]
        return {"namespaces_and_links_left": left}

    @staticmethod
    def _stop(proc: subprocess.Popen, timeout: float) -> None:
        if proc.poll() is None:
            try:
                proc.send_signal(signal.SIGINT)
                proc.wait(timeout)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)

    # ---- processes -------------------------------------------------------------------------
    def env(self, side: str) -> Dict[str, str]:
        """Return the DDS environment of a process in namespace ``side`` ('a' or 'b')."""
        env = dict(os.environ)
        for var in ("ROS_LOCALHOST_ONLY", "ROS_DISCOVERY_SERVER", "FASTRTPS_DEFAULT_PROFILES_FILE",
                    "FASTDDS_DEFAULT_PROFILES_FILE", "RMW_FASTRTPS_USE_QOS_FROM_XML"):
            env.pop(var, None)
        env.update({
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
            "ROS_STATIC_PEERS": self.addr_b if side == "a" else self.addr_a,
            "ROS_DOMAIN_ID": str(self.domain_id),
            "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4",  # no shared memory: data must use the link
            "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
            "ROS_LOG_DIR": str(self.workdir / "ros_log"),
            "PYTHONUNBUFFERED": "1",
        })
        return env

    def start(self, name: str, side: str, cmd: List[str],
              stdin: Optional[int] = None) -> subprocess.Popen:
        """
        Start ``cmd`` inside namespace ``side``; output to ``<workdir>/<name>.log``.

        ``stdin``: as for ``subprocess.Popen`` (``subprocess.PIPE`` to send it commands).
        """
        ns = self.ns_a if side == "a" else self.ns_b
        log = self.workdir / f"{name}.log"
        self.logs[name] = log
        # Own session: a Ctrl-C at the terminal reaches only this process, which then
        # stops the children in order. `ip netns exec` execs, so the pid is the program's.
        proc = subprocess.Popen(["ip", "netns", "exec", ns, *cmd], env=self.env(side),
                                stdin=stdin, stdout=open(log, "w"), stderr=subprocess.STDOUT,
                                start_new_session=True, cwd=REPO)
        self.procs[name] = proc
        return proc

    def check_alive(self, names: List[str]) -> None:
        for name in names:
            proc = self.procs[name]
            if proc.poll() is not None:
                raise BenchError(f"{name} exited with status {proc.returncode}:\n"
                                 + self.log_tail(name))

    def log_tail(self, name: str, lines: int = 25) -> str:
        text = self.logs[name].read_text(errors="replace") if name in self.logs else ""
        return "\n".join(text.splitlines()[-lines:])

    # ---- link state and impairments ----------------------------------------------------------
    def tc(self, *args: str, check: bool = True) -> str:
        return run(["ip", "netns", "exec", self.ns_a, "tc", *args], check=check)

    def counters(self) -> Dict[str, Dict[str, int]]:
        """Byte/packet counters of both veth ends and both loopbacks."""
        out = {}
        for label, ns, dev in (("veth_a", self.ns_a, self.veth_a),
                               ("veth_b", self.ns_b, self.veth_b),
                               ("lo_a", self.ns_a, "lo"), ("lo_b", self.ns_b, "lo")):
            shown = run(["ip", "-n", ns, "-s", "-j", "link", "show", dev])
            stats = json.loads(shown)[0]["stats64"]
            out[label] = {"tx_bytes": stats["tx"]["bytes"], "tx_packets": stats["tx"]["packets"],
                          "rx_bytes": stats["rx"]["bytes"], "rx_packets": stats["rx"]["packets"]}
        return out

    def qdisc_drops(self) -> int:
        """Packets dropped on A's egress by the tc qdiscs (netem or the clsact filters)."""
        qdiscs = json.loads(self.tc("-s", "-j", "qdisc", "show", "dev", self.veth_a) or "[]")
        return int(sum(q.get("drops", 0) for q in qdiscs))

    def set_delay(self, delay_ms: float) -> None:
        if self.impairment == "netem":
            self.tc("qdisc", "add", "dev", self.veth_a, "root", "netem", "delay", f"{delay_ms}ms")
            return
        proc = self.start("delay_line", "a", [sys.executable, str(HERE / "_netns_delay.py"),
                                              "--dev", self.veth_a, "--tap", self.tap,
                                              "--delay-ms", str(delay_ms)])
        deadline = time.monotonic() + 20
        while f"ready {self.tap}" not in self.logs["delay_line"].read_text():
            if proc.poll() is not None or time.monotonic() > deadline:
                raise BenchError("the delay line did not start:\n" + self.log_tail("delay_line"))
            time.sleep(0.05)
        run(["ip", "-n", self.ns_a, "link", "set", self.tap, "up"])
        self.tc("filter", "add", "dev", self.veth_a, "egress", "pref", str(DELAY_PREF),
                "protocol", "all", "u32", "match", "u32", "0", "0",
                "action", "mirred", "egress", "redirect", "dev", self.tap)

    def clear_delay(self) -> Optional[str]:
        if self.impairment == "netem":
            self.tc("qdisc", "del", "dev", self.veth_a, "root")
            return None
        self.tc("filter", "del", "dev", self.veth_a, "egress", "pref", str(DELAY_PREF))
        proc = self.procs.pop("delay_line")
        self._stop(proc, 5.0)  # releases what it still holds, prints its counts
        return self.log_tail("delay_line", 1)

    def set_loss(self, loss_percent: float) -> None:
        if self.impairment == "netem":
            self.tc("qdisc", "add", "dev", self.veth_a, "root", "netem", "loss",
                    f"{loss_percent}%")
            return
        threshold = int(round(loss_percent / 100.0 * 2 ** 32))
        self.tc("filter", "add", "dev", self.veth_a, "egress", "pref", str(LOSS_PREF),
                "bpf", "da", "bytecode", BPF_LOSS.format(threshold=threshold))

    def clear_loss(self) -> None:
        if self.impairment == "netem":
            self.tc("qdisc", "del", "dev", self.veth_a, "root")
        else:
            self.tc("filter", "del", "dev", self.veth_a, "egress", "pref", str(LOSS_PREF))

    def link(self, state: str) -> None:
        run(["ip", "-n", self.ns_a, "link", "set", self.veth_a, state])


# ---- reading the collectors' files ------------------------------------------------------
def checked_machine(name: str, check: bool, root_hint: str = ROOT_HINT) -> Optional[int]:
    """
    Return the exit status when the benchmark must not run, or None when it can.

    With ``check`` (``--check``): print "ok" or the reason, and 0 or 1. Otherwise: 2 with
    the reason on stderr if this machine cannot make the rig (``root_hint`` where it is
    root that is missing), else None.
    """
    reason = preflight()
    reason = root_hint if reason == ROOT_HINT else reason
    if check:
        print(reason or "ok")
        return 1 if reason else 0
    if reason:
        print(f"{name}: {reason}", file=sys.stderr)
        return 2
    return None


def run_in_rig(name: str, host: TwoHost, workdir: Path, body: Callable[[], object],
               keep_logs: Optional[Path], log_glob: str = "*.*") -> Tuple[object, int, dict]:
    """
    Run ``body()`` in the rig and always take the rig down; return (result, code, teardown).

    SIGINT, SIGTERM and SIGHUP interrupt ``body`` (code 130), a BenchError ends it (code 1,
    the message on stderr); either way the namespaces, the link and the children are
    removed (code 1 if some could not be), the logs matching ``log_glob`` copied to
    ``keep_logs`` if given, and ``workdir`` deleted. ``result`` is None unless ``body``
    returned.
    """
    atexit.register(host.teardown)

    def on_signal(signum, _frame):
        raise Interrupted(signal.Signals(signum).name)
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, on_signal)
    result, code = None, 0
    try:
        result = body()
    except BenchError as err:
        print(f"{name}: {err}", file=sys.stderr)
        code = 1
    except Interrupted as sig:
        print(f"{name}: interrupted ({sig}); tearing down", file=sys.stderr)
        code = 130
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            signal.signal(sig, signal.SIG_IGN)  # a second Ctrl-C must not stop the clean-up
        teardown = host.teardown()
        if teardown.get("namespaces_and_links_left"):
            print(f"{name}: could not remove {teardown['namespaces_and_links_left']}",
                  file=sys.stderr)
            code = code or 1
        if keep_logs:
            keep_logs.mkdir(parents=True, exist_ok=True)
            for f in workdir.glob(log_glob):
                shutil.copy(f, keep_logs / f.name)
        shutil.rmtree(workdir, ignore_errors=True)
    return result, code, teardown


def read_lines(path: Path) -> List[dict]:
    rows = []
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError:  # a line cut by a hard kill
                pass
    return rows


def wait_for_topic(path: Path, topic: str, timeout: float, host: TwoHost,
                   alive: List[str]) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        host.check_alive(alive)
        for row in read_lines(path):
            if row["topic"] == topic:
                return row
        time.sleep(0.2)
    raise BenchError(f"no '{topic}' at {path.name} within {timeout:.0f} s: discovery across "
                     "the veth failed?\n" + "\n".join(
                         f"--- {n} ---\n{host.log_tail(n)}" for n in alive))


# ---- analysis -----------------------------------------------------------------------------
class Nearest:
    """
    Look up by header stamp (ns): exact, else the nearest within ``tol_ns``.

    Open-loop predictions are stamped ``last stamp + k dt`` in integer ns while the
    simulator's stamps come from float epoch seconds (~0.2 us resolution), so the same
    sample time can differ by a few hundred ns.
    """

    def __init__(self, table: Dict[int, object], tol_ns: int = 1_000_000) -> None:
        self.table = table
        self.keys = np.asarray(sorted(table), dtype=np.int64)
        self.tol_ns = tol_ns

    def get(self, stamp: int):
        if stamp in self.table:
            return self.table[stamp]
        if self.keys.size == 0:
            return None
        i = int(np.searchsorted(self.keys, stamp))
        best = min((k for k in (i - 1, i) if 0 <= k < self.keys.size),
                   key=lambda k: abs(int(self.keys[k]) - stamp))
        key = int(self.keys[best])
        return self.table[key] if abs(key - stamp) <= self.tol_ns else None


def analyse(rows_a: List[dict], rows_b: List[dict], phases: List[dict], t_start_ns: int,
            tolerance: float, margin_s: float, rate_factor: float) -> dict:
    """
    Per-phase latency, loss and accuracy, the outage behaviour and the series to plot.

    A measurement's publication time is its DDS source timestamp (``src``, ns); arrivals in
    B are DDS reception timestamps (``recv``). An estimate is *measurement-driven* when the
    observer also published ``output_error`` with its stamp (it does for every accepted
    measurement); any other ``estimated_state`` is an open-loop *prediction* (published
    while no measurement arrives).
    """
    pub: Dict[int, int] = {}  # stamp -> publication time
    for r in rows_b + rows_a:
        if r["topic"] == "measured_output":
            pub[r["stamp"]] = r["src"]
    meas_b: Dict[int, int] = {}
    for r in rows_b:
        if r["topic"] == "measured_output":
            meas_b.setdefault(r["stamp"], r["recv"])
    truth_b = {r["stamp"]: np.asarray(r["v"]) for r in rows_b if r["topic"] == "true_state"}
    truth_a = {r["stamp"]: np.asarray(r["v"]) for r in rows_a if r["topic"] == "true_state"}
    truth = Nearest({**truth_a, **truth_b})  # B's copy where B has one (same values)
    pub_near = Nearest(pub)
    err_stamps = {r["stamp"] for r in rows_b if r["topic"] == "output_error"}
    est_rows = [r for r in rows_b if r["topic"] == "estimated_state"]
    real: Dict[int, dict] = {}
    for r in est_rows:
        if r["stamp"] in err_stamps:
            real[r["stamp"]] = r  # the last one: a prediction for that stamp may come first
    chosen = {id(r) for r in real.values()}
    pred = [r for r in est_rows if id(r) not in chosen]
    diags = [r for r in rows_b if r["topic"] == "/diagnostics"]

    def error(row: dict) -> Optional[float]:
        x = truth.get(row["stamp"])
        return None if x is None else float(np.linalg.norm(x - np.asarray(row["v"])))

    def err_stats(errs: List[float]) -> dict:
        return {"n": len(errs), "mean": float(np.mean(errs)) if errs else None,
                "rms": float(np.sqrt(np.mean(np.square(errs)))) if errs else None,
                "max": float(np.max(errs)) if errs else None}

    series = {"t_s": [], "error_norm": [], "estimate_latency_ms": [], "link_latency_ms": [],
              "predicted_t_s": [], "predicted_error_norm": []}
    for stamp, t_pub in sorted(pub.items(), key=lambda kv: kv[1]):
        if stamp in real:
            series["t_s"].append((t_pub - t_start_ns) * 1e-9)
            series["error_norm"].append(error(real[stamp]))
            series["estimate_latency_ms"].append((real[stamp]["recv"] - t_pub) * 1e-6)
            series["link_latency_ms"].append((meas_b[stamp] - t_pub) * 1e-6
                                             if stamp in meas_b else None)
    for r in pred:
        series["predicted_t_s"].append((r["recv"] - t_start_ns) * 1e-9)
        series["predicted_error_norm"].append(error(r))

    results = []
    for ph in phases:
        # Measurements in flight when the link changed belong to neither phase.
        lo_ns = ph["start_ns"] + (int(margin_s * 1e9) if ph["name"] != "outage" else 0)
        hi_ns = ph["end_ns"]
        stamps = [s for s, t in pub.items() if lo_ns <= t < hi_ns]
        got = [s for s in stamps if s in real]
        link = sorted(s for s in stamps if s in meas_b)
        recv_b = sorted(meas_b[s] for s in link)
        sent = sorted(pub[s] for s in stamps)
        pred_in = [r for r in pred if ph["start_ns"] <= r["recv"] < ph["end_ns"]]
        res = {
            "name": ph["name"], "seconds": (ph["end_ns"] - ph["start_ns"]) * 1e-9,
            "impairment": ph["impairment"],
            "published": len(stamps),
            "estimates": len(got),
            "estimate_loss": (1 - len(got) / len(stamps)) if stamps else None,
            "link_received": len(link),
            "link_loss": (1 - len(link) / len(stamps)) if stamps else None,
            "estimate_latency_ms": percentiles([(real[s]["recv"] - pub[s]) * 1e-6 for s in got]),
            "estimate_latency_app_ms": percentiles([(real[s]["arrival"] - pub[s]) * 1e-6
                                                    for s in got]),
            "link_latency_ms": percentiles([(meas_b[s] - pub[s]) * 1e-6 for s in link]),
            # A silence at B longer than the longest publication gap is the link's (or
            # B's receive thread's); a publication gap is the simulator falling behind.
            "longest_silence_at_b_ms": (float(np.max(np.diff(recv_b))) * 1e-6
                                        if len(recv_b) > 1 else None),
            "longest_publication_gap_ms": (float(np.max(np.diff(sent))) * 1e-6
                                           if len(sent) > 1 else None),
            "error_norm": err_stats([e for e in (error(real[s]) for s in got) if e is not None]),
            "predicted_estimates": len(pred_in),
            "predicted_error_norm": err_stats([e for e in map(error, pred_in) if e is not None]),
            "counters_delta": ph["counters_delta"],
        }
        for key in ("qdisc_drops", "delay_line"):
            if key in ph:
                res[key] = ph[key]
        results.append(res)

    by_name = {ph["name"]: ph for ph in phases}
    outage, recovery = by_name["outage"], by_name["recovery"]
    t_down, t_up = outage["start_ns"], outage["end_ns"]

    # During the outage: what the observer published, and what it said.
    in_out = [r for r in pred if t_down <= r["recv"] < t_up]
    lags = [(r["recv"] - p) * 1e-6 for r in in_out if (p := pub_near.get(r["stamp"])) is not None]
    stamps_out = [r["stamp"] for r in in_out]
    outage_report = {
        "seconds": (t_up - t_down) * 1e-9,
        "measurements_received_in_b": sum(1 for t in meas_b.values() if t_down <= t < t_up),
        "measurement_driven_estimates_arrived": sum(1 for r in real.values()
                                                    if t_down <= r["recv"] < t_up),
        "predicted_estimates_arrived": len(in_out),
        "predicted_rate_hz": len(in_out) / max((t_up - t_down) * 1e-9, 1e-9),
        "predicted_stamp_span_s": ((max(stamps_out) - min(stamps_out)) * 1e-9
                                   if stamps_out else None),
        # How late a prediction for stamp s arrives after the (lost) measurement of s was sent.
        "predicted_latency_ms": percentiles(lags),
        "predicted_error_norm": err_stats([e for e in map(error, in_out) if e is not None]),
    }
    interesting = ("update_rate_hz", "accepted")
    outage_report["diagnostics"] = [
        {"t_s_from_link_down": round((d["arrival"] - t_down) * 1e-9, 3), "level": d["level"],
         "message": d["message"],
         **{k: v for k, v in d["values"].items()
            if k in interesting or any(w in k for w in ("event.", "stale", "predict", "gap"))}}
        for d in diags if t_down - 1e9 <= d["arrival"] < t_up + 2e9]
    during = [d for d in diags if t_down <= d["arrival"] < t_up]
    first_warn = next((d for d in diags if d["arrival"] >= t_down and d["level"] >= 1), None)
    first_ok = next((d for d in diags if d["arrival"] >= t_up and d["level"] == 0), None)
    outage_report.update({
        "diagnostics_levels_during": sorted({d["level"] for d in during}),
        "diagnostics_first_and_last_message_during": ([during[0]["message"], during[-1]["message"]]
                                                      if during else []),
        "first_warning_after_link_down_s": ((first_warn["arrival"] - t_down) * 1e-9
                                            if first_warn else None),
        "first_ok_after_link_up_s": (first_ok["arrival"] - t_up) * 1e-9 if first_ok else None,
        "diagnostics_period_observed_s": (float(np.median(np.diff([d["arrival"] for d in diags])))
                                          * 1e-9 if len(diags) > 2 else None),
    })

    # Re-convergence: from link-up, the first time after which the error of the
    # measurement-driven estimates stays below the tolerance for the rest of the phase.
    rec = sorted((pub[s], real[s]) for s in real
                 if s in pub and t_up <= pub[s] < recovery["end_ns"])
    rec_err = [(t, e) for t, r in rec if (e := error(r)) is not None]
    reconv = None
    if rec_err:
        above = [i for i, (_, e) in enumerate(rec_err) if e >= tolerance]
        if not above:
            reconv = (rec_err[0][0] - t_up) * 1e-9
        elif above[-1] + 1 < len(rec_err):
            reconv = (rec_err[above[-1] + 1][0] - t_up) * 1e-9
    first_after = min((r["recv"] for r in real.values() if r["recv"] >= t_up), default=None)
    loss_end = by_name["loss"]["end_ns"]
    before = [e for s, r in real.items() if s in pub and loss_end - 1e9 <= pub[s] < loss_end
              and (e := error(r)) is not None]
    recovery_report = {
        "tolerance": tolerance,
        "error_before_outage_max": max(before) if before else None,
        "error_peak_after_link_up": max((e for _, e in rec_err), default=None),
        "first_measurement_driven_estimate_after_link_up_s": ((first_after - t_up) * 1e-9
                                                              if first_after else None),
        "reconverged_after_link_up_s": reconv,
        "reconverged_after_link_up_simulated_s": (reconv * rate_factor
                                                  if reconv is not None else None),
        "error_at_end": rec_err[-1][1] if rec_err else None,
    }
    # Stamps on estimated_state in arrival order: a step back means a consumer saw a
    # prediction for a time and then a measurement-driven estimate for an earlier one.
    by_arrival = sorted(est_rows, key=lambda r: r["recv"])
    backs = [(a["stamp"] - b["stamp"]) * 1e-6 for a, b in zip(by_arrival, by_arrival[1:])
             if b["stamp"] <= a["stamp"]]
    series["diagnostics"] = [{"t_s": (d["arrival"] - t_start_ns) * 1e-9, "level": d["level"]}
                             for d in diags]
    series["estimate_arrivals_s"] = [(r["recv"] - t_start_ns) * 1e-9 for r in est_rows]
    return {"phases": results, "outage": outage_report, "recovery": recovery_report,
            "series": series,
            "counts": {"published": len(pub), "estimated_state_messages": len(est_rows),
                       "measurement_driven_estimates": len(real), "predicted_estimates": len(pred),
                       "true_state_b": len(truth_b), "true_state_a": len(truth_a),
                       "diagnostics": len(diags),
                       "estimated_state_stamp_steps_back": len(backs),
                       "estimated_state_stamp_step_back_max_ms": max(backs, default=None)}}


def traffic_check(result: dict) -> dict:
    """Did the data cross the veth? Bytes on A's veth vs the messages B received."""
    base = next(p for p in result["phases"] if p["name"] == "baseline")
    outage = next(p for p in result["phases"] if p["name"] == "outage")
    tx = base["counters_delta"]["veth_a"]["tx_bytes"]
    rx_b = base["counters_delta"]["veth_b"]["rx_bytes"]
    received = base["link_received"]
    # A JointState sample on the wire is > 80 bytes (Ethernet+IP+UDP 42, RTPS header and
    # DATA submessage ~44, payload); B's collector alone received `received` of them.
    passed = bool(received > 0 and rx_b >= 80 * received and tx >= 80 * received)
    return {
        "baseline_veth_a_tx_bytes": tx, "baseline_veth_b_rx_bytes": rx_b,
        "baseline_veth_a_tx_packets": base["counters_delta"]["veth_a"]["tx_packets"],
        "baseline_measurements_received_in_b": received,
        "baseline_veth_bytes_per_published_measurement": tx / max(base["published"], 1),
        "outage_veth_b_rx_bytes": outage["counters_delta"]["veth_b"]["rx_bytes"],
        "outage_measurements_received_in_b": outage["link_received"],
        # In-namespace traffic (simulator -> collector A, observer -> collector B): with
        # LOCALHOST range rmw_fastrtps adds its own shared-memory transport, used inside a
        # namespace; the loopback counters show how little of it is UDP.
        "baseline_lo_a_tx_bytes": base["counters_delta"]["lo_a"]["tx_bytes"],
        "baseline_lo_b_tx_bytes": base["counters_delta"]["lo_b"]["tx_bytes"],
        "passed": passed,
        "rule": "baseline: B received measurements and the veth carried >= 80 bytes per "
                "measurement B's collector received; during the outage nothing reached B",
    }


# ---- output ---------------------------------------------------------------------------------
def fmt(v, spec=".1f") -> str:
    return "-" if v is None else format(v, spec)


def print_table(result: dict) -> None:
    print(f"\n{'phase':<9} {'s':>5} {'publ.':>6} {'est.':>6} {'loss%':>6} {'pred.':>5} "
          f"{'est. latency p50/p99/max ms':>28} {'link p50/p99/max ms':>22} "
          f"{'|e| mean':>9} {'|e| max':>9} {'veth A->B kB':>12}")
    for p in result["phases"]:
        lat, link = p["estimate_latency_ms"], p["link_latency_ms"]
        loss = None if p["estimate_loss"] is None else 100 * p["estimate_loss"]
        lat_text = (fmt(lat["p50"], ".2f") + " / " + fmt(lat["p99"], ".2f") + " / "
                    + fmt(lat["max"], ".1f"))
        link_text = (fmt(link["p50"], ".2f") + " / " + fmt(link["p99"], ".2f") + " / "
                     + fmt(link["max"], ".1f"))
        print(f"{p['name']:<9} {p['seconds']:5.1f} {p['published']:6d} {p['estimates']:6d} "
              f"{fmt(loss):>6} {p['predicted_estimates']:5d} "
              f"{lat_text:>28} {link_text:>22} "
              f"{fmt(p['error_norm']['mean'], '.2e'):>9} {fmt(p['error_norm']['max'], '.2e'):>9} "
              f"{p['counters_delta']['veth_a']['tx_bytes'] / 1e3:12.1f}")
    o, r = result["outage"], result["recovery"]
    msgs = o["diagnostics_first_and_last_message_during"]
    print(f"\noutage ({o['seconds']:.1f} s): {o['measurements_received_in_b']} measurements and "
          f"{o['measurement_driven_estimates_arrived']} measurement-driven estimates reached B; "
          f"{o['predicted_estimates_arrived']} open-loop predictions "
          f"({o['predicted_rate_hz']:.1f} Hz, "
          f"|e| max {fmt(o['predicted_error_norm']['max'], '.2e')}); /diagnostics levels "
          f"{o['diagnostics_levels_during']}, first warning "
          f"{fmt(o['first_warning_after_link_down_s'], '.2f')} s after link-down, OK again "
          f"{fmt(o['first_ok_after_link_up_s'], '.2f')} s after link-up")
    if msgs:
        print(f"  diagnostics during: '{msgs[0]}' ... '{msgs[-1]}'")
    print(f"recovery: first measurement-driven estimate "
          f"{fmt(r['first_measurement_driven_estimate_after_link_up_s'], '.3f')} s after link-up, "
          f"peak |e| {fmt(r['error_peak_after_link_up'], '.2e')} (last second before the outage "
          f"{fmt(r['error_before_outage_max'], '.2e')}), below {r['tolerance']} "
          f"{fmt(r['reconverged_after_link_up_s'], '.3f')} s after link-up")
    t = result["traffic_check"]
    print(f"traffic check: baseline veth A tx {t['baseline_veth_a_tx_bytes']} B, B rx "
          f"{t['baseline_veth_b_rx_bytes']} B for {t['baseline_measurements_received_in_b']} "
          f"measurements at B ({t['baseline_veth_bytes_per_published_measurement']:.0f} B per "
          f"published measurement); outage: B rx {t['outage_veth_b_rx_bytes']} B -> "
          f"{'PASSED' if t['passed'] else 'FAILED'}")


def plot(result: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = result["series"]
    t = np.asarray(s["t_s"])
    floor = 1e-16  # an exact estimate (the noise-free truth shares the model) drawn here
    err = np.maximum([np.nan if e is None else e for e in s["error_norm"]], floor)
    lat = np.asarray(s["estimate_latency_ms"], dtype=float)
    link = np.asarray([np.nan if v is None else v for v in s["link_latency_ms"]], dtype=float)
    fig, axes = plt.subplots(3, 1, figsize=(11, 8), sharex=True,
                             gridspec_kw={"height_ratios": [3, 3, 1.4]})
    colors = {"warmup": "#eeeeee", "baseline": "#d9f0d3", "delay": "#fee0b6", "loss": "#fdd0a2",
              "outage": "#f4a582", "recovery": "#d1e5f0"}
    for ax in axes:
        for ph in result["phase_times"]:
            ax.axvspan(ph["start_s"], ph["end_s"], color=colors.get(ph["name"], "#f0f0f0"), lw=0)
    for ph in result["phase_times"]:
        axes[0].text((ph["start_s"] + ph["end_s"]) / 2, 1.02, ph["name"], ha="center",
                     va="bottom", fontsize=8, transform=axes[0].get_xaxis_transform())
    axes[0].semilogy(t, err, ".", ms=1.5, color="C0", label="measurement-driven estimate")
    pred_t = np.asarray(s["predicted_t_s"], dtype=float)
    if pred_t.size:
        pred_e = np.maximum([np.nan if e is None else e for e in s["predicted_error_norm"]], floor)
        axes[0].semilogy(pred_t, pred_e, ".", ms=2.5, color="C1", label="open-loop prediction")
    axes[0].axhline(result["recovery"]["tolerance"], color="k", ls="--", lw=0.8,
                    label=f"tolerance {result['recovery']['tolerance']}")
    axes[0].set_ylabel("‖x − x̂‖ (0 drawn at 1e-16)", fontsize=9)
    axes[0].legend(loc="upper right", fontsize=8, markerscale=4)
    axes[1].semilogy(t, link, ".", ms=1.5, color="C2", label="link: measurement A → B")
    axes[1].semilogy(t, lat, ".", ms=1.5, color="C3",
                     label="estimate: measurement in A → estimate in B")
    axes[1].set_ylabel("latency (ms)")
    axes[1].legend(loc="upper right", fontsize=8, markerscale=6)
    arrivals = np.asarray(s["estimate_arrivals_s"])
    if arrivals.size:
        bins = np.arange(0, arrivals.max() + 0.1, 0.1)
        counts, edges = np.histogram(arrivals, bins)
        axes[2].step(edges[:-1], counts / 0.1, where="post", color="C0", lw=0.8,
                     label="estimates arriving in B (1/s)")
    diag = s["diagnostics"]
    if diag:
        ax2 = axes[2].twinx()
        ax2.step([d["t_s"] for d in diag], [d["level"] for d in diag], where="post", color="C3",
                 lw=1.0, label="/diagnostics level")
        ax2.set_ylim(-0.2, 3.2)
        ax2.set_yticks([0, 1, 2, 3], ["OK", "WARN", "ERROR", "STALE"], fontsize=7)
    axes[2].set_ylabel("estimates/s", fontsize=8)
    axes[2].set_xlabel("wall time since the simulator started (s)")
    axes[2].legend(loc="lower left", fontsize=7)
    fig.suptitle(f"Two namespaces over a veth ({result['impairment']['method']} impairments): "
                 "plant in A, observer in B", fontsize=10)
    fig.tight_layout()
    from nn_smo_ros.plotting import write_png  # the package's compact palette PNG
    write_png(fig, path)
    plt.close(fig)


# ---- the run ---------------------------------------------------------------------------------
def run_benchmark(args, host: TwoHost, workdir: Path) -> dict:
    config = ((REPO / args.config).resolve() if not Path(args.config).is_absolute()
              else Path(args.config))
    if not config.exists():
        raise BenchError(f"config not found: {config}")
    stale = cleanup_stale()
    isolation = host.setup()
    file_a, file_b = workdir / "collector_a.jsonl", workdir / "collector_b.jsonl"
    py = sys.executable
    host.start("collector_a", "a", [py, str(HERE / "_netns_collector.py"), "--out", str(file_a),
                                    "--name", "collector_a",
                                    "--topic", "measured_output:best_effort",
                                    "--topic", "true_state:best_effort"])
    host.start("collector_b", "b", [py, str(HERE / "_netns_collector.py"), "--out", str(file_b),
                                    "--name", "collector_b",
                                    "--topic", "measured_output:best_effort",
                                    "--topic", "true_state:best_effort",
                                    "--topic", "estimated_state:reliable",
                                    "--topic", "output_error:reliable", "--diagnostics"])
    qos = ["-p", f"qos.reliability:={args.reliability}", "-p", f"qos.depth:={args.depth}"]
    host.start("observer_node", "b", executable("observer_node") + [
        "--ros-args", "--params-file", str(config), *qos,
        "-p", f"observer.diagnostics_period:={args.diagnostics_period}"])
    # The simulator waits for its three subscribers of measured_output (the observer and the
    # collector in B across the link, the collector in A), so discovery has worked first.
    host.start("plant_simulator_node", "a", executable("plant_simulator_node") + [
        "--ros-args", "--params-file", str(config), *qos, "-p", "simulation.horizon:=0.0",
        "-p", f"simulator.rate_factor:={args.rate_factor}",
        "-p", "simulator.wait_for_subscribers:=3", "-p", "simulator.wait_timeout:=120.0",
        *[arg for p in args.sim_param for arg in ("-p", p)]])
    everyone = ["collector_a", "collector_b", "observer_node", "plant_simulator_node"]
    first = wait_for_topic(file_a, "measured_output", args.start_timeout, host, everyone)
    t_start_ns = first["arrival"]
    wait_for_topic(file_b, "estimated_state", 30, host, everyone)

    phases: List[dict] = []

    def phase(name: str, seconds: float, impairment: str, on=None, off=None) -> dict:
        if on:
            on()
        c0, d0, t0 = host.counters(), host.qdisc_drops(), time.time_ns()
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            host.check_alive(everyone)
            time.sleep(min(0.1, max(0.0, deadline - time.monotonic())))
        t1, c1, d1 = time.time_ns(), host.counters(), host.qdisc_drops()
        ph = {"name": name, "impairment": impairment, "start_ns": t0, "end_ns": t1,
              "counters_delta": {k: {f: c1[k][f] - c0[k][f] for f in c0[k]} for k in c0},
              "qdisc_drops": d1 - d0}
        if off:
            extra = off()
            if extra:
                ph["delay_line"] = extra
        phases.append(ph)
        print(f"  {name:<9} {seconds:5.1f} s  ({impairment})", flush=True)
        return ph

    print(f"namespaces {host.ns_a} ({host.addr_a}) <-> {host.ns_b} ({host.addr_b}), "
          f"impairments: {host.impairment}; phases:", flush=True)
    warm = max(0.0, args.warmup_seconds - (time.time_ns() - t_start_ns) * 1e-9)
    phase("warmup", warm, "none (the estimate converges from xhat0)")
    phase("baseline", args.phase_seconds, "none")
    phase("delay", args.phase_seconds, f"{args.delay_ms} ms one-way delay on A's egress",
          lambda: host.set_delay(args.delay_ms), host.clear_delay)
    phase("loss", args.phase_seconds, f"{args.loss_percent} % random loss on A's egress",
          lambda: host.set_loss(args.loss_percent), host.clear_loss)
    phase("outage", args.outage_seconds, f"link down for {args.outage_seconds} s",
          lambda: host.link("down"), lambda: host.link("up"))
    phase("recovery", args.phase_seconds, "none (link up again)")
    time.sleep(0.5)  # the last estimates of the recovery phase still on their way
    for name in ("plant_simulator_node", "observer_node", "collector_a", "collector_b"):
        host._stop(host.procs[name], 5.0)
    logs = {name: host.logs[name].read_text(errors="replace") for name in everyone}

    result = analyse(read_lines(file_a), read_lines(file_b), phases, t_start_ns,
                     args.tolerance, args.margin_seconds, args.rate_factor)
    result["phase_times"] = [{"name": p["name"], "start_s": (p["start_ns"] - t_start_ns) * 1e-9,
                              "end_s": (p["end_ns"] - t_start_ns) * 1e-9} for p in phases]
    result["traffic_check"] = traffic_check(result)
    result["isolation"] = isolation
    result["stale_namespaces_removed"] = stale
    # The observer's own account of gaps (it warns when it starts predicting open loop).
    result["observer_log_excerpt"] = [line for line in logs["observer_node"].splitlines()
                                      if any(w in line for w in ("gap", "predict", "resumed",
                                                                 "stale"))][-30:]
    result["impairment"] = {
        "method": host.impairment,
        "where": f"egress of {host.veth_a} (namespace A -> B); B -> A is unimpaired",
        "note": ("tc netem" if host.impairment == "netem" else
                 "kernel without sch_netem: loss by a classic-BPF tc filter (kernel random "
                 "number below the loss fraction -> drop), delay by tc mirred into a TAP "
                 "read by benchmarks/_netns_delay.py, which sends each frame on the veth "
                 "after the delay with a qdisc-bypassing AF_PACKET socket")}
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--config", default="config/sin_cos_oscillator.yaml")
    parser.add_argument("--phase-seconds", type=float, default=15.0,
                        help="length of the baseline, delay, loss and recovery phases (s)")
    parser.add_argument("--warmup-seconds", type=float, default=10.0,
                        help="wall time from the first measurement before the baseline (s)")
    parser.add_argument("--outage-seconds", type=float, default=2.0, help="link down for (s)")
    parser.add_argument("--delay-ms", type=float, default=20.0)
    parser.add_argument("--loss-percent", type=float, default=5.0)
    parser.add_argument("--rate-factor", type=float, default=1.0,
                        help="simulated s per wall s (1: real time, 100 Hz at dt = 0.01 s)")
    parser.add_argument("--reliability", choices=("best_effort", "reliable"),
                        default="best_effort",
                        help="QoS of the measurement topics (the package default: best effort)")
    parser.add_argument("--depth", type=int, default=10, help="qos.depth of the nodes")
    parser.add_argument("--diagnostics-period", type=float, default=0.2,
                        help="observer.diagnostics_period (s), fine enough to see the outage")
    parser.add_argument("--tolerance", type=float, default=0.05,
                        help="re-convergence tolerance on ||x - xhat|| (the config's "
                             "evaluation.threshold)")
    parser.add_argument("--margin-seconds", type=float, default=0.25,
                        help="the first this many s of each phase are left out of its "
                             "statistics (messages in flight when the link changed)")
    parser.add_argument("--start-timeout", type=float, default=120.0,
                        help="wait this long for the simulator's first measurement (s)")
    parser.add_argument("--sim-param", action="append", default=[], metavar="NAME:=VALUE",
                        help="extra -p for the simulator only, e.g. simulation.substeps:=10 "
                             "(a truth finer than the observer's model); repeatable")
    parser.add_argument("--impairment", choices=("auto", "netem", "emulated"), default="auto")
    parser.add_argument(
        "--out", type=Path, default=Path("benchmark_output"),
        help="where the JSON and the figures go (docs/benchmarks: the committed ones)")
    parser.add_argument("--keep-logs", type=Path, help="copy the processes' logs and the "
                                                       "collectors' files here")
    parser.add_argument("--no-figure", action="store_true")
    parser.add_argument("--check", action="store_true",
                        help="only say whether this machine can run the benchmark")
    args = parser.parse_args()

    stop = checked_machine("two_host", args.check)
    if stop is not None:
        return stop

    workdir = Path(tempfile.mkdtemp(prefix="two_host_"))
    host = TwoHost(workdir, args.impairment)
    load0 = os.getloadavg()
    started = time.time()
    result, code, teardown = run_in_rig("two_host", host, workdir,
                                        lambda: run_benchmark(args, host, workdir),
                                        args.keep_logs)
    if result is None:
        return code

    dt = config_dt(args.config)
    result["teardown"] = teardown
    result["run"] = {
        "command": "sudo .venv/bin/python benchmarks/two_host.py " + " ".join(sys.argv[1:]),
        "config": args.config, "phase_seconds": args.phase_seconds,
        "warmup_seconds": args.warmup_seconds, "outage_seconds": args.outage_seconds,
        "delay_ms": args.delay_ms, "loss_percent": args.loss_percent,
        "rate_factor": args.rate_factor, "simulation_dt_s": dt,
        "measurement_rate_hz": args.rate_factor / dt if dt else None,
        "sim_params": args.sim_param,
        "qos_reliability": args.reliability, "qos_depth": args.depth,
        "diagnostics_period_s": args.diagnostics_period, "margin_seconds": args.margin_seconds,
        "namespaces": [host.ns_a, host.ns_b], "veth": [host.veth_a, host.veth_b],
        "addresses": [f"{host.addr_a}/30", f"{host.addr_b}/30"], "ros_domain_id": host.domain_id,
        "dds_environment": {k: host.env("a")[k] for k in
                            ("ROS_AUTOMATIC_DISCOVERY_RANGE", "FASTDDS_BUILTIN_TRANSPORTS",
                             "RMW_IMPLEMENTATION")},
        "static_peers": {"a": host.addr_b, "b": host.addr_a},
        "wall_seconds": time.time() - started,
    }
    result["machine"] = {
        "platform": platform.platform(), "machine": platform.machine(), "cpus": os.cpu_count(),
        "python": platform.python_version(), "torch": version("torch"), "rclpy": version("rclpy"),
        "fastdds": version("fastrtps"), "rmw_fastrtps_cpp": version("rmw-fastrtps-cpp"),
        "iproute2": run(["ip", "-V"], check=False).strip(),
        "load_average_before": load0, "load_average_after": os.getloadavg(),
    }
    print_table(result)
    args.out.mkdir(parents=True, exist_ok=True)
    # The full series go into the figure; the JSON keeps them at 0.1 s resolution.
    series = result.pop("series")
    result["series_0p1s"] = downsample(series)
    saved = dump_json(result, args.out / "two_host.json.gz")  # a sixth of indented JSON
    if not args.no_figure:
        result["series"] = series
        plot(result, args.out / "two_host.png")
        result.pop("series")
    print(f"\nwrote {saved}"
          + ("" if args.no_figure else f" and {args.out / 'two_host.png'}"))
    if not result["traffic_check"]["passed"]:
        print("two_host: the traffic check FAILED (see traffic_check in the JSON)",
              file=sys.stderr)
        return 1
    return code


def downsample(series: dict, step: float = 0.1) -> dict:
    """Per 0.1 s bin: max error norm, median estimate latency, estimates in the bin."""
    t = np.asarray(series["t_s"])
    if t.size == 0:
        return {}
    err = np.asarray([np.nan if e is None else e for e in series["error_norm"]], dtype=float)
    lat = np.asarray(series["estimate_latency_ms"], dtype=float)
    idx = np.floor(t / step).astype(int)
    out = {"t_s": [], "error_norm_max": [], "estimate_latency_ms_median": [], "estimates": []}
    for k in np.unique(idx):
        sel = idx == k
        out["t_s"].append(round(k * step, 3))
        e = err[sel]
        out["error_norm_max"].append(None if np.all(np.isnan(e)) else float(np.nanmax(e)))
        out["estimate_latency_ms_median"].append(float(np.median(lat[sel])))
        out["estimates"].append(int(sel.sum()))
    return out


if __name__ == "__main__":
    sys.exit(main())
