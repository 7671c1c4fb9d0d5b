"""The one ``main()`` shape of this package's nodes (Jazzy: ``rclpy.init`` returns None)."""
from __future__ import annotations

import sys
from typing import Callable, List, Optional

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
