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
The two-host benchmark (``benchmarks/two_host.py``), shortened to 4 s phases.

Plant and observer in two network namespaces joined by a veth: it needs root and a
usable ``ip netns``, and is skipped otherwise. About 40 s on two cores. Checks that the
estimates crossed the link in every phase except the outage, that the delay phase adds
its 20 ms, that the estimate is within tolerance again after the outage, and that the
namespaces are gone afterwards.
"""
import sys
from pathlib import Path

import pytest

from netns_helpers import rig_unavailable, run_rig_benchmark

from nn_smo_ros.results_file import load_json

pytestmark = pytest.mark.ros
REPO = Path(__file__).resolve().parent.parent
SCRIPT = REPO / "benchmarks" / "two_host.py"
# The config's evaluation.threshold, which the README's convergence claims use (below
# 0.05 from t = 8 s on). After a 2 s outage the open-loop prediction (or the re-started
# observer) must bring the error back below it within the 4 s recovery phase.
TOLERANCE = 0.05


def test_two_host_shortened(tmp_path):
    reason = rig_unavailable(SCRIPT)
    if reason:
        pytest.skip(reason)
    proc, out = run_rig_benchmark(
        [sys.executable, str(SCRIPT), "--phase-seconds", "4", "--warmup-seconds", "6",
         "--tolerance", str(TOLERANCE), "--out", str(tmp_path), "--no-figure"],
        timeout=150)
    assert proc.returncode == 0, out

    result = load_json(tmp_path / "two_host.json.gz")
    phases = {p["name"]: p for p in result["phases"]}
    for name in ("baseline", "delay", "loss", "recovery"):
        p = phases[name]
        assert p["published"] > 200 and p["estimates"] > 0.5 * p["published"], (name, out)
    # Link down: nothing crossed (open-loop predictions made in B do not count).
    assert phases["outage"]["estimates"] == 0, out
    assert result["outage"]["measurements_received_in_b"] == 0, out
    assert result["traffic_check"]["passed"], result["traffic_check"]
    # One-way delay of 20 ms on A's egress: no estimate can beat it (median and minimum;
    # the first 0.25 s of the phase, messages already in flight, are left out). The
    # minimum is allowed slack: netem's timer releases a packet early, by up to
    # 150 µs in the CI runs of faster machines (19.972 and 19.849 ms; 19.984 ms in
    # docs/benchmarks/two_host.json.gz); without the impairment the link's minimum is
    # 0.02 ms and its median 0.56 ms, so the delay is still plainly there.
    assert phases["delay"]["estimate_latency_ms"]["p50"] >= 20.0, phases["delay"]
    # The emulated delay line (kernels without sch_netem, as this project's VMs) holds each
    # frame from its own read, so it can never release one early. Its early minima in
    # earlier CI runs (18.45 and 11.7 ms) were a hold started before the read, fixed. Real
    # netem keeps the slack: on session 8's machine it released up to ~1.6 ms early. (0.1 ms
    # off 20: the hold is on the monotonic clock, the DDS stamps on the realtime one.)
    floor = 19.9 if result["impairment"]["method"] == "emulated" else 18.0
    assert phases["delay"]["link_latency_ms"]["min"] >= floor, phases["delay"]
    assert phases["baseline"]["estimate_latency_ms"]["p50"] < 20.0, phases["baseline"]
    rec = result["recovery"]
    assert rec["reconverged_after_link_up_s"] is not None, (rec, out)
    assert rec["error_at_end"] < TOLERANCE, rec
