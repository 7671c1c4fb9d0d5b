# Copyright 2026 nn_smo_ros maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Train the gain network from recorded bags (the logic behind ``nn_smo_train --bag``).

Only the measured output and the input reach training, exactly as with simulated data
(:func:`nn_smo_ros.experiment.train`). Everything that could make the run pointless is
checked before the first optimiser step: the topics and their types, the usable samples,
damaged files. A true-state topic in the bag, if any, is used afterwards for an
evaluation report only.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np
import torch

from ..config import Config
from ..core.metrics import estimation_metrics
from ..core.recorded import RecordedRun
from ..experiment import RecordedData, observer_for, recorded_training_data
from .measurements import Recording, read_recording
from .rosbag2 import BagError, BagReader


@dataclass
class BagEvaluation:
    """The trained observer against the recorded true state (one stretch of the bag)."""

    t: np.ndarray
    x: np.ndarray
    xhat: np.ndarray
    metrics: Dict[str, Any]


def load_bag_data(cfg: Config, paths: Sequence[Path], output_topic: str, input_topic: str,
                  state_topic: str = "", accept_damaged: bool = False
                  ) -> Tuple[List[Recording], RecordedData]:
    """
    Read and check the bags, and cut them into training segments (no training yet).

    Each bag is a recording of its own (runs are never interleaved). Raises
    :class:`BagError` for a bag that is not what training needs, including a damaged file
    unless ``accept_damaged`` (then only its readable part is used).
    """
    readers = [BagReader([p]) for p in paths]
    problems = [p for r in readers for p in r.problems]
    if problems and not accept_damaged:
        raise BagError("damaged bag file(s), refusing to train on part of a recording:\n  "
                       + "\n  ".join(p.describe() for p in problems)
                       + "\n(pass --accept-damaged to train on the readable part)")
    plant = cfg.plant
    recordings, runs = [], []
    for path, reader in zip(paths, readers):
        try:
            rec = read_recording(reader, plant.output_names, plant.input_names,
                                 plant.state_names, output_topic, input_topic, state_topic)
        except BagError as err:
            raise BagError(f"bag '{path}': {err}") from None
        recordings.append(rec)
        runs.append(RecordedRun(
            rec.output.t, rec.output.values,
            rec.input.t if rec.input is not None else np.zeros(0),
            rec.input.values if rec.input is not None else np.zeros((0, plant.p)),
            rec.state.t if rec.state is not None else None,
            rec.state.values if rec.state is not None else None))
    return recordings, recorded_training_data(cfg, runs)


def evaluate_on_recording(cfg: Config, gain_network: torch.nn.Module, data: RecordedData
                          ) -> Optional[BagEvaluation]:
    """
    Run the observer over the longest stretch that has the true state; None if none has.

    The observer starts at ``observer.xhat0`` at the stretch's first sample, as the node
    would; the metrics cover the samples that have a recorded true state.
    """
    with_truth = [p for p in data.pieces if p.x is not None]
    if not with_truth:
        return None
    piece = max(with_truth, key=lambda p: p.t.shape[0])
    t = piece.t - piece.t[0]
    observer = observer_for(cfg, gain_network)
    dtype = torch.float64
    with torch.no_grad():
        xhat = observer.rollout(torch.as_tensor(t, dtype=dtype),
                                torch.as_tensor(piece.u, dtype=dtype),
                                torch.as_tensor(piece.y, dtype=dtype)[None],
                                torch.tensor([cfg.xhat0], dtype=dtype)).xhat[0].numpy()
    known = np.all(np.isfinite(piece.x), axis=1)  # the truth may start a little late
    t, x, xhat = t[known], piece.x[known], xhat[known]
    metrics = estimation_metrics(t, x[None], xhat[None], cfg.plant.state_names,
                                 cfg.evaluation.transient, cfg.evaluation.threshold)
    return BagEvaluation(t, x, xhat, metrics)


def bag_data_source(paths: Sequence[Path], output_topic: str, input_topic: str,
                    recordings: Sequence[Recording], data: RecordedData) -> Dict[str, Any]:
    """Where the training data came from, for the model file's metadata."""
    skipped: Dict[str, int] = {}
    for rec in recordings:
        for why, n in rec.output.skipped.items():
            skipped[why] = skipped.get(why, 0) + n
    return {"kind": "bag", "bags": [str(p) for p in paths], "output_topic": output_topic,
            "input_topic": input_topic,
            "samples": int(sum(r.output.t.size for r in recordings)), "skipped": skipped,
            "resampled": data.resampled, "segments": int(data.train.y.shape[0]),
            "damaged": [p for r in recordings for p in r.problems]}
