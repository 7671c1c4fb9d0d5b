"""Test-wide setup: DDS stays on loopback, each test process has its own ROS domain.

This runs before any test module imports rclpy.
"""
import os
import sys
from pathlib import Path

# Network rule: DDS discovery on loopback only, and a domain id of this process's own so
# that parallel test runs never hear each other (valid ids: 0-101 on Linux).
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["ROS_DOMAIN_ID"] = str(1 + os.getpid() % 100)
os.environ.pop("ROS_STATIC_PEERS", None)

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "test"))  # helper plants for plugin tests
sys.path.insert(1, str(REPO))  # the research bench (experiments/), run from the checkout
