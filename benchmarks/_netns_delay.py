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
A fixed-delay line for one interface's egress, for kernels without ``sch_netem``.

Used by ``benchmarks/two_host.py`` when ``tc qdisc ... netem`` is not available (this
project's VM kernel is built without ``CONFIG_NET_SCH_NETEM``). It must run inside the
network namespace that owns ``--dev``:

1. it creates a TAP device (``--tap``) and prints ``ready <tap>`` on stdout;
2. the caller brings the TAP up and redirects the device's egress into it
   (``tc filter add dev DEV egress ... action mirred egress redirect dev TAP``);
3. every frame read from the TAP is held for ``--delay-ms`` and then transmitted on
   ``--dev`` through an ``AF_PACKET`` socket with ``PACKET_QDISC_BYPASS``, which skips the
   tc egress hook (so a released frame is not redirected again).

The frames are whole Ethernet frames as the kernel built them for ``--dev`` (MAC header
included), so the peer receives exactly what it would have received ``--delay-ms`` earlier.
A frame is never released early; the lateness (scheduling on a busy machine) is what the
benchmark measures anyway. On SIGTERM/SIGINT (after the caller removed the redirect) the
frames still held are released when due, then the program prints its counts
(``frames``, ``send_errors``, ``late_ms_p99``) and exits.
"""
from __future__ import annotations

import argparse
import fcntl
import heapq
import os
import select
import signal
import socket
import struct
import sys
import time

TUNSETIFF = 0x400454CA
IFF_TAP = 0x0002
IFF_NO_PI = 0x1000
SOL_PACKET = 263
PACKET_QDISC_BYPASS = 20
ETH_P_ALL = 0x0003


def open_tap(name: str) -> int:
    """Create (or attach to) TAP device ``name`` in this namespace; returns its fd."""
    fd = os.open("/dev/net/tun", os.O_RDWR)
    fcntl.ioctl(fd, TUNSETIFF, struct.pack("16sH", name.encode(), IFF_TAP | IFF_NO_PI))
    os.set_blocking(fd, False)
    return fd


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--dev", required=True, help="interface whose egress is delayed")
    parser.add_argument("--tap", required=True, help="name of the TAP device to create")
    parser.add_argument("--delay-ms", type=float, required=True, help="one-way delay (ms)")
    args = parser.parse_args()
    delay = args.delay_ms * 1e-3  # s
    tap = open_tap(args.tap)
    out = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(ETH_P_ALL))
    out.setsockopt(SOL_PACKET, PACKET_QDISC_BYPASS, 1)  # skip tc egress: no redirect loop
    out.bind((args.dev, 0))
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    print(f"ready {args.tap}", flush=True)
    held: list = []  # heap of (release time (s, monotonic), sequence, frame)
    seq = 0
    late = []  # release lateness (s) per frame
    send_errors = 0
    while not stop:
        timeout = max(0.0, held[0][0] - time.monotonic()) if held else 0.2
        try:
            ready, _, _ = select.select([tap], [], [], timeout)
        except InterruptedError:
            continue
        if ready:
            while True:  # drain everything queued on the TAP
                try:
                    frame = os.read(tap, 65536)
                except BlockingIOError:
                    break
                # Held from its own read, never from a time taken before it: a frame that
                # came while this loop was off the CPU would otherwise leave early (11.7 ms
                # of a 20 ms delay in a CI run on the loaded two-core machine).
                heapq.heappush(held, (time.monotonic() + delay, seq, frame))
                seq += 1
        now = time.monotonic()
        while held and held[0][0] <= now:
            due, _, frame = heapq.heappop(held)
            try:
                out.send(frame)
            except OSError:  # link down: the frame is lost, as on a real wire
                send_errors += 1
            late.append(now - due)
    while held:  # release what is still held on schedule: never early, never dropped
        due, _, frame = heapq.heappop(held)
        time.sleep(max(0.0, due - time.monotonic()))
        try:
            out.send(frame)
        except OSError:
            send_errors += 1
    late.sort()
    p99 = late[int(0.99 * (len(late) - 1))] * 1e3 if late else float("nan")
    print(f"frames {seq} send_errors {send_errors} late_ms_p99 {p99:.3f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
