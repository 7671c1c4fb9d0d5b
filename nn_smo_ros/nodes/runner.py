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

"""The one ``main()`` shape of this package's nodes (Jazzy: ``rclpy.init`` returns None)."""
from __future__ import annotations

import argparse
import gc
import json
import os
import signal
import sys
from typing import Callable, Dict, List, Optional

import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from ..config import ConfigError
from ..core.errors import ModelFileError
from ..core.threads import use_one_intra_op_thread


def run_node(make_node: Callable[[], Node], tag: str, args: Optional[List[str]] = None) -> int:
    """
    Init rclpy, build the node, spin until SIGINT/SIGTERM (or ``node.finished``), clean up.

    Returns the exit status: 0, or 2 when the node cannot start (bad parameters, a model
    it refuses, a parameter file rcl cannot parse), with the reason on stderr.

    SIGINT and SIGTERM only ask the loop to stop: rclpy's own handlers shut the context
    down at once, so a timer callback running at that moment (diagnostics, a publish)
    failed with "publisher's context is invalid" and the process exited 1. Here the
    callback in progress finishes, the loop ends within one spin timeout (0.1 s), and
    ``destroy_node`` still has a valid context (the recorder finishes its bag there).
    A second signal interrupts at once (a callback that hangs). After a signal, once the
    node and the context are closed, the process ends at once (``os._exit``): the
    interpreter's own teardown of torch takes about 0.5 s, which alone would put a
    SIGTERM'd node near a second on a loaded machine.
    """
    # Two intra-op threads ruin the tail latency on small machines; the tick is tiny.
    use_one_intra_op_thread()
    stop = {"signal": None}

    def on_signal(signum, _frame) -> None:
        if stop["signal"] is not None:
            raise KeyboardInterrupt
        stop["signal"] = signum

    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as err:
        print(f"[{tag}] cannot start: {err}", file=sys.stderr)
        return 2
    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    node = None
    code = 0
    try:
        node = make_node()
        # Everything loaded so far (torch, rclpy, the model: millions of objects) is moved
        # out of the collector's reach: a full collection traversing it stalls a tick by
        # tens of ms, the 1 kHz latency benchmark's worst tail.
        gc.collect()
        gc.freeze()
        # One executor for the node's life: rclpy.spin_once(node) adds and removes the node
        # on the global executor at every call, which costs more than the observer's tick.
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while (stop["signal"] is None and rclpy.ok()
               and not getattr(node, "finished", False)):
            executor.spin_once(timeout_sec=0.1)
    except (ConfigError, ModelFileError) as err:
        print(f"[{tag}] cannot start: {err}", file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        try:
            if node is not None:
                node.destroy_node()
        finally:
            rclpy.try_shutdown()
            for s, handler in previous.items():
                signal.signal(s, handler)
    # Not under coverage: it writes its data in the teardown skipped here.
    if stop["signal"] is not None and "coverage" not in sys.modules:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


def ros_value(value) -> str:
    """
    Format a Python value as a ``-p name:=value`` literal of the right ROS type.

    A float always has a dot (``5.0e-05``): YAML 1.1 reads ``5e-05`` as a string.
    """
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        mantissa, _, exponent = repr(value).partition("e")
        if mantissa.lstrip("-").isdigit():
            mantissa += ".0"
        return mantissa + ("e" + exponent if exponent else "")
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(ros_value(v) for v in value) + "]"
    if isinstance(value, str):
        return json.dumps(value)  # quoted, so that 'y' or '1' stay strings
    return str(value)


def cli_overrides(parser: argparse.ArgumentParser, argv: List[str],
                  mapping: Dict[str, str]) -> List[str]:
    """
    Turn an executable's own flags into parameter overrides for ``rclpy.init``.

    ``argv`` is what follows the program name; flags before ``--ros-args`` are parsed by
    ``parser`` and each given one (``mapping``: argparse dest -> parameter name) becomes
    ``-p name:=value`` after the user's own ``--ros-args`` part, so the flags win over a
    ``--params-file``. Returns the arguments for ``rclpy.init``.
    """
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        own, ros = argv[:i], argv[i + 1:]
    else:
        own, ros = argv, []
    args = parser.parse_args(own)
    extra: List[str] = []
    for dest, name in mapping.items():
        value = getattr(args, dest, None)
        if value is None or value is False or value == []:
            continue
        extra += ["-p", f"{name}:={ros_value(value)}"]
    return [parser.prog, "--ros-args", *ros, *extra]
