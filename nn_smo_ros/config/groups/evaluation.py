"""``evaluation.*``: Offline evaluation (nn_smo_train, nn_smo_evaluate, the research bench)."""
from __future__ import annotations

from typing import Tuple

from ..schema import ParamSpec
from ..schema import parameter as _p

PARAMETERS: Tuple[ParamSpec, ...] = (
    _p("evaluation.trajectories", "int", 50, "Held-out initial conditions", low=1),
    _p("evaluation.horizon", "float", 20.0, "Evaluation horizon (s)", low=0.0),
    _p("evaluation.seed", "int", 1000, "Seed of held-out ICs and noise (differs from training)",
       low=0),
    _p("evaluation.transient", "float", 5.0, "Start of the after-transient window (s)", low=0.0),
    _p("evaluation.threshold", "float", 0.05, "Error-norm bound for the convergence time",
       low=0.0),
    _p("evaluation.named_x0", "float[]", [],
       "Plant state of the named test condition (the paper's); [] = simulation.x0"),
    _p("evaluation.named_xhat0", "float[]", [],
       "Observer state of the named test condition; [] = observer.xhat0"),
)
