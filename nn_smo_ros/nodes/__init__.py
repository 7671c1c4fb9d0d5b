"""Thin rclpy adapters around the core: the plant simulator and the observer nodes."""
import os

# A node's per-tick arrays are tiny: BLAS worker threads only add wake-up latency (and, on
# a small machine, fight the executor for the cores). Set before NumPy loads its BLAS;
# a value the user exported wins.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
