"""nn_smo_ros: neural-network-gain sliding-mode observers (software sensors) for ROS 2."""

__version__ = "0.1.0"
