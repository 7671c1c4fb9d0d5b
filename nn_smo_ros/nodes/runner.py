"""The one ``main()`` shape of this package's nodes (Jazzy: ``rclpy.init`` returns None)."""
from __future__ import annotations

import argparse
import json
import sys
from typing import Callable, Dict, List, Optional

import rclpy
import torch
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from ..config import ConfigError
from ..core.model_file import ModelFileError


def run_node(make_node: Callable[[], Node], tag: str, args: Optional[List[str]] = None) -> int:
    """Init rclpy, build the node, spin until shutdown (or ``node.finished``), clean up.

    Returns the exit status: 0, or 2 when the node cannot start (bad parameters, a model
    it refuses, a parameter file rcl cannot parse), with the reason on stderr.
    """
    # Two intra-op threads ruin the tail latency on small machines; the tick is tiny.
    torch.set_num_threads(1)
    try:
        rclpy.init(args=args)
    except RCLError as err:
        print(f"[{tag}] cannot start: {err}", file=sys.stderr)
        return 2
    node = None
    code = 0
    try:
        node = make_node()
        while rclpy.ok() and not getattr(node, "finished", False):
            rclpy.spin_once(node, timeout_sec=0.1)
    except (ConfigError, ModelFileError) as err:
        print(f"[{tag}] cannot start: {err}", file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def _ros_value(value) -> str:
    """A Python value as a ``-p name:=value`` literal of the right ROS type."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_ros_value(v) for v in value) + "]"
    if isinstance(value, str):
        return json.dumps(value)  # quoted, so that 'y' or '1' stay strings
    return str(value)


def cli_overrides(parser: argparse.ArgumentParser, argv: List[str],
                  mapping: Dict[str, str]) -> List[str]:
    """Turn an executable's own flags into parameter overrides for ``rclpy.init``.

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
        extra += ["-p", f"{name}:={_ros_value(value)}"]
    return [parser.prog, "--ros-args", *ros, *extra]
