"""
The research bench.

It holds the reproduction of the paper, the comparison against tuned classical observers
and the ablation ladder.

Run from a checkout (``python -m experiments.reproduce``, ``python -m experiments.compare``,
``python -m experiments.ablate``); it is not installed with the package. It builds on the
package's evaluation API (:mod:`nn_smo_ros.evaluation`, :mod:`nn_smo_ros.experiment`).
"""
