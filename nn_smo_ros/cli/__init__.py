"""Command-line entry points (console scripts) of nn_smo_ros."""
