"""Train the gain network from recorded bags (the logic behind ``nn_smo_train --bag``).

Only the measured output and the input reach training, exactly as with simulated data
(:func:`nn_smo_ros.experiment.train`). Everything that could make the run pointless is
checked before the first optimiser step: the topics and their types, the usable samples,
damaged files. A true-state topic in the bag, if any, is used afterwards for an
evaluation report only.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Optional, Sequence

import numpy as np
import torch

from ..config import Config
from ..core.metrics import estimation_metrics
from ..core.observer import Observer
from ..experiment import RecordedData, recorded_training_data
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
                  ) -> tuple[Recording, RecordedData]:
    """Read and check the bags, and cut them into training segments (no training yet).

    Raises :class:`BagError` for a bag that is not what training needs, including a
    damaged file unless ``accept_damaged`` (then only its readable part is used).
    """
    reader = BagReader(paths)
    if reader.problems and not accept_damaged:
        raise BagError("damaged bag file(s), refusing to train on part of a recording:\n  "
                       + "\n  ".join(p.describe() for p in reader.problems)
                       + "\n(pass --accept-damaged to train on the readable part)")
    plant = cfg.plant
    recording = read_recording(reader, plant.output_names, plant.input_names, plant.state_names,
                               output_topic, input_topic, state_topic)
    t_u = recording.input.t if recording.input is not None else np.zeros(0)
    u = recording.input.values if recording.input is not None else np.zeros((0, plant.p))
    t_x = recording.state.t if recording.state is not None else None
    x = recording.state.values if recording.state is not None else None
    data = recorded_training_data(cfg, recording.output.t, recording.output.values, t_u, u, t_x, x)
    return recording, data


def evaluate_on_recording(cfg: Config, gain_network: torch.nn.Module, data: RecordedData
                          ) -> Optional[BagEvaluation]:
    """Run the observer over the longest stretch that has the true state; None if none has.

    The observer starts at ``observer.xhat0`` at the stretch's first sample, as the node
    would; the metrics cover the samples that have a recorded true state.
    """
    with_truth = [p for p in data.pieces if p.x is not None]
    if not with_truth:
        return None
    piece = max(with_truth, key=lambda p: p.t.shape[0])
    t = piece.t - piece.t[0]
    observer = Observer(cfg.plant, cfg.observer_settings(), gain_network)
    dtype = torch.float64
    with torch.no_grad():
        xhat = observer.rollout(torch.as_tensor(t, dtype=dtype), torch.as_tensor(piece.u, dtype=dtype),
                                torch.as_tensor(piece.y, dtype=dtype)[None],
                                torch.tensor([cfg.xhat0], dtype=dtype)).xhat[0].numpy()
    known = np.all(np.isfinite(piece.x), axis=1)  # the truth may start a little late
    t, x, xhat = t[known], piece.x[known], xhat[known]
    metrics = estimation_metrics(t, x[None], xhat[None], cfg.plant.state_names,
                                 cfg["evaluation.transient"], cfg["evaluation.threshold"])
    return BagEvaluation(t, x, xhat, metrics)


def bag_data_source(paths: Sequence[Path], output_topic: str, input_topic: str,
                    recording: Recording, data: RecordedData) -> Dict[str, Any]:
    """Where the training data came from, for the model file's metadata."""
    return {"kind": "bag", "bags": [str(p) for p in paths], "output_topic": output_topic,
            "input_topic": input_topic, "samples": int(recording.output.t.size),
            "skipped": dict(recording.output.skipped), "resampled": data.resampling.resampled,
            "segments": int(data.train.y.shape[0]), "damaged": recording.problems}
