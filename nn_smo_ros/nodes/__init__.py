"""Thin rclpy adapters around the core: the plant simulator and the observer nodes."""
