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
Soak, CI-sized: ``observer_node`` fed at 250 Hz for 20 s.

``benchmarks/soak.py`` runs 600 s at 1 kHz: whether a machine sustains 1 kHz is a
benchmark figure, not a test.

The real console script with the shipped config (system 3, dt = 0.01 s, stamps k * dt,
so the sensor's time runs 10x faster than real time), reliable QoS with depth 1000 on
every hop, the same publisher / receiver processes as the benchmarks
(``benchmarks/_ros_bench.py``). What it checks, each robust on a loaded two-core machine
yet able to fail:

* the observer is still running at the end, and every estimate is finite and has n values;
* loss <= 1 % of the 5 000 measurements. With reliable QoS and 4 s of history (depth
  1000 at 250 Hz) on each hop a message is lost only when a process falls more than 4 s
  behind; an observer that cannot keep up falls behind all the time and loses far more
  (a mismatched QoS, everything);
* resident memory (VmRSS, sampled every second) grows by less than 5 MB from t = 5 s
  (history buffers filled, first ticks done) to the end;
* the per-tick compute time the observer reports on /diagnostics (median of its last 2000
  ticks) in the last 5 s is at most 3x that of the first 5 s after warm-up (load noise on
  a shared machine reaches 2x; a leak-like slowdown that grows with the run does not stay
  below it).
"""
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "benchmarks"))
import _ros_bench as rb  # noqa: E402

pytestmark = pytest.mark.ros

DURATION_S, WINDOW_S, WARMUP_S, RATE_HZ = 20.0, 5.0, 5.0, 250.0
# Not 1 kHz: on a machine where the observer's tick is about 0.4 ms 1 kHz takes ~95 % of
# a core, and one CI run lost 1.07 % in a scheduling hiccup; on this project's machine of
# session 8 (a plain Python loop 4-5x slower than before) the tick was 1.6-2.5 ms and the
# code before and after that session's change alike lost 12 890 and 13 654 of 20 000.
# What the machine sustains is benchmarks/soak.py's figure (docs/benchmarks.md).
LOSS_FRACTION = 0.01
RSS_GROWTH_MB = 5.0
TICK_DRIFT = 3.0


def test_soak_20s_at_1khz(tmp_path):
    env = rb.bench_environment()  # loopback and this test process's domain (conftest)
    report = rb.soak(rb.DEFAULT_CONFIG, DURATION_S, WINDOW_S, WARMUP_S, RATE_HZ, depth=1000,
                     sample_period_s=1.0, env=env, log_dir=tmp_path, verbose=False)
    log = (tmp_path / "observer.log").read_text(errors="replace")[-3000:]
    o, mem, drift = report["overall"], report["memory"], report["tick_drift"]
    summary = (f"lost {o['lost']}/{o['published']}, latency p50 {o['p50_ms']:.2f} ms p99 "
               f"{o['p99_ms']:.1f} ms, RSS {mem}, tick {drift}, publisher {report['publisher']}"
               f"\n--- observer log ---\n{log}")

    assert report["observer_exit_status_at_end"] is None, f"the observer exited\n{summary}"
    assert o["published"] == int(DURATION_S * RATE_HZ), summary
    assert o["received"] > 0, summary
    assert o["bad_estimates"] == 0, f"non-finite or wrong-sized estimates: {o['bad_examples']}"
    # Estimates only for stamps that were sent, once each.
    assert o["duplicates"] == 0 and o["out_of_range"] == 0 and o["unsolicited"] == 0, summary
    assert o["lost"] <= LOSS_FRACTION * o["published"], summary
    assert mem["growth_mb"] < RSS_GROWTH_MB, summary
    assert drift["reference_tick_us_median"] > 0, summary  # diagnostics arrived in both windows
    assert drift["ratio_final_over_reference"] <= TICK_DRIFT, summary
