"""rosbag2 MCAP bags: writer, reader and measurement extraction (uses mcap, not rclpy)."""
from .rosbag2 import (BagError, BagReader, BagWriter, RawMessage, ReadProblem, TopicInfo,
                      bag_files, message_definition, qos_profile_dict)

__all__ = ["BagError", "BagReader", "BagWriter", "RawMessage", "ReadProblem", "TopicInfo",
           "bag_files", "message_definition", "qos_profile_dict"]
