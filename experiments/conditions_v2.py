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
Test conditions v2 (issue 16): the conditions users meet, written by one seeded command.

For every configuration of a shipped model (a system and its output), and every
:data:`VARIANTS` entry:

* the truth is the configured plant integrated finely (RK4, :data:`TRUTH_SUBSTEPS`
  sub-steps per sample), with its coefficients scaled by the variant's ``param_scale``
  (a model mismatch: every observer keeps the nominal model);
* output noise of ``noise_fraction`` × each output's spread (max - min of the noise-free
  output over the nominal in-domain test trajectories), one Gaussian sequence per set and
  seed, the same for every observer;
* the sets: ``in_domain`` and ``out_of_domain`` (:data:`TEST_COUNT` conditions each, drawn
  as :func:`nn_smo_ros.evaluation.make_test_sets` draws them, with :data:`SEED`), ``named``
  (the paper's condition), ``tuning`` (:data:`TUNING_COUNT` in-domain conditions of
  another seed, with their true states: the oracle tuning) and ``training`` (the first
  :data:`TUNING_COUNT` conditions of the learned observer's own training draw,
  ``training.seed``, over ``training.horizon``: the state-free tuning sees only their
  measurements, as the learned observer did).

``python -m experiments.conditions_v2`` writes the sets' hashes (:func:`set_hash`) to
:data:`MANIFEST`; the tests regenerate sets and check them against it.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np
import torch

from nn_smo_ros.config import Config, load_config
from nn_smo_ros.evaluation import (MAX_REDRAWS, TestSet, _constrained, draw_plans,
                                   plant_escaped)
from nn_smo_ros.experiment import initial_conditions, simulate_measurements
from nn_smo_ros.core.simulation import Trajectories
from nn_smo_ros.core.threads import use_one_intra_op_thread

REPO = Path(__file__).resolve().parent.parent
#: The hashes of every set, written by ``python -m experiments.conditions_v2 --write``.
MANIFEST = Path(__file__).resolve().parent / "conditions_v2.json"
#: A seed the project never used before v2 (issue 16: "a seed the project never used").
SEED = 271828
TEST_COUNT = 50
TUNING_COUNT = 10
#: RK4 sub-steps of the truth per sample (the observers' models take one step per sample).
TRUTH_SUBSTEPS = 10
#: The configurations of the shipped models (``models/<observer.model>``).
CONFIGS = ("sin_cos_oscillator", "sin_cos_oscillator_sum", "harmonic_oscillator",
           "reverse_duffing", "reverse_duffing_noisy", "sanfelice", "sanfelice_modified",
           "rossler", "three_tank_exp1", "three_tank_exp2")


@dataclass(frozen=True)
class Variant:
    """A test condition: output noise (a fraction of each output's spread), a mismatch."""

    name: str
    noise_fraction: float = 0.0
    param_scale: float = 1.0

    @property
    def mismatch(self) -> bool:
        return self.param_scale != 1.0


VARIANTS = (Variant("nominal"), Variant("noise_1pct", 0.01), Variant("noise_10pct", 0.10),
            Variant("mismatch_plus10", 0.0, 1.10), Variant("mismatch_minus10", 0.0, 0.90),
            Variant("mismatch_plus10_noise_1pct", 0.01, 1.10),
            Variant("mismatch_minus10_noise_1pct", 0.01, 0.90))
VARIANT_BY_NAME = {v.name: v for v in VARIANTS}
#: The sets scored (tests) and the two the tuning uses.
TEST_SETS = ("in_domain", "out_of_domain", "named")
SET_NAMES = TEST_SETS + ("tuning", "training")


@dataclass
class Sizes:
    """How many conditions, and how long: the full run's, or ``--quick``'s."""

    test: int = TEST_COUNT
    tuning: int = TUNING_COUNT
    horizon_scale: float = 1.0
    #: Every how many-th candidate of the baselines' lists is tried (quick: a sparse grid).
    candidate_stride: int = 1


QUICK = Sizes(test=3, tuning=2, horizon_scale=0.1, candidate_stride=9)


@dataclass
class Conditions:
    """Every set of one configuration and variant, and what made them."""

    config: str
    variant: Variant
    noise_std: List[float]  # per output, absolute
    perturbed: Dict[str, float]  # the truth's coefficients that differ from the model's
    sets: Dict[str, TestSet]
    horizon: float
    transient: float
    sizes: Sizes = field(default_factory=Sizes)

    def hashes(self) -> Dict[str, str]:
        return {name: set_hash(s) for name, s in self.sets.items()}


def set_hash(test_set: TestSet) -> str:
    """
    Return the SHA-256 of a set's conditions and data, as float32 (16 hex digits).

    float32, so that a last-bit difference of a vectorised ``sin`` between two CPUs does
    not change the hash, while any real change of the data does.
    """
    digest = hashlib.sha256()
    traj = test_set.trajectories
    for tensor in (test_set.x0, test_set.xhat0, traj.t, traj.u, traj.x, traj.y):
        digest.update(np.ascontiguousarray(tensor.numpy(), dtype=np.float32).tobytes())
    return digest.hexdigest()[:16]


def config_path(name: str) -> Path:
    """Return the path of a configuration of :data:`CONFIGS`."""
    return REPO / "config" / f"{name}.yaml"


def truth_config(cfg: Config, variant: Variant) -> Config:
    """Return the configuration whose truth is the variant's: fine RK4, noise-free."""
    overrides = {"simulation.integrator": "rk4", "simulation.substeps": TRUTH_SUBSTEPS,
                 "simulation.measurement_noise_std": 0.0, "simulation.process_noise_std": 0.0}
    if variant.mismatch:
        overrides.update({f"simulation.plant_params.{k}": v * variant.param_scale
                          for k, v in cfg.plant.calibratable_params().items()})
    return cfg.with_overrides(overrides)


def _noisy(traj: Trajectories, std: Sequence[float], seed: int) -> Trajectories:
    if not any(std):
        return traj
    gen = torch.Generator().manual_seed(seed)
    noise = torch.randn(traj.y.shape, generator=gen, dtype=traj.y.dtype)
    return Trajectories(t=traj.t, u=traj.u, x=traj.x,
                        y=traj.y + noise * torch.tensor(std, dtype=traj.y.dtype))


def _draws(cfg: Config, sizes: Sizes) -> Dict[str, Tuple[Callable, int, int]]:
    """Per set: ``draw(count, seed) -> (x0, xhat0)``, the count and the seed."""
    plans = draw_plans(cfg, sizes.test, SEED, sizes.tuning)
    train_x0, train_xhat0 = initial_conditions(cfg, cfg.training.trajectories,
                                               cfg.training.seed,
                                               cfg.training.include_default_ic)
    return {
        "in_domain": plans["in_domain"], "out_of_domain": plans["out_of_domain"],
        "named": plans["named"], "tuning": plans["validation"],
        # The learned observer's own training draw first; redraws come from its box.
        "training": (lambda c, sd: (train_x0[:c], train_xhat0[:c]) if sd == SEED else
                     initial_conditions(cfg, c, sd, include_default=False),
                     min(sizes.tuning, len(train_x0)), SEED),
    }


def _noise_free_sets(cfg: Config, variant: Variant, sizes: Sizes, horizon: float
                     ) -> Dict[str, TestSet]:
    """
    Simulate every set of one truth in one batch, noise-free.

    A condition from which the plant escapes (:func:`plant_escaped`) is drawn again from its
    set's region with seeds ``seed + 1000 j``, and only the redrawn ones are simulated
    again; the named condition is never redrawn.
    """
    truth = truth_config(cfg, variant)
    draws = _draws(cfg, sizes)
    train_horizon = cfg.training.horizon * sizes.horizon_scale
    span = max(horizon, train_horizon)
    pairs = {name: _constrained(cfg, *draw(count, seed))
             for name, (draw, count, seed) in draws.items()}
    x0 = torch.cat([p[0] for p in pairs.values()])
    traj = simulate_measurements(truth, x0, span, 0)
    owner = [name for name, p in pairs.items() for _ in range(len(p[0]))]
    escaped = plant_escaped(truth, traj)
    for j in range(1, MAX_REDRAWS + 1):
        if not escaped.any():
            break
        rows = torch.nonzero(escaped).flatten().tolist()
        for name in sorted({owner[i] for i in rows} - {"named"}):
            mine = [i for i in rows if owner[i] == name]
            draw, _, seed = draws[name]
            nx0, nxhat0 = _constrained(cfg, *draw(len(mine), seed + 1000 * j))
            first = owner.index(name)
            x0s, xhat0s = pairs[name]
            x0s[[i - first for i in mine]], xhat0s[[i - first for i in mine]] = nx0, nxhat0
            x0[mine] = nx0
        again = simulate_measurements(truth, x0[rows], span, 0)
        traj.x[rows], traj.y[rows] = again.x, again.y
        escaped = plant_escaped(truth, traj)
        if escaped[[i for i, o in enumerate(owner) if o == "named"]].any():
            break
    if escaped.any():
        where = sorted({owner[i] for i in torch.nonzero(escaped).flatten().tolist()})
        raise ValueError(f"{cfg.source}, {variant.name}: the plant '{cfg.plant.name}' escapes "
                         f"from {int(escaped.sum())} initial condition(s) of the sets {where} "
                         f"even after redrawing; narrow the boxes (training.x0_low/high)")
    sets, start = {}, 0
    for name, (set_x0, set_xhat0) in pairs.items():
        rows = slice(start, start + len(set_x0))
        start += len(set_x0)
        steps = int(round((train_horizon if name == "training" else horizon)
                          / cfg.dt)) + 1
        sets[name] = TestSet(name, set_x0, set_xhat0, Trajectories(
            t=traj.t[:steps], u=traj.u[:steps], x=traj.x[rows, :steps].clone(),
            y=traj.y[rows, :steps].clone()))
    return sets


_TRUTHS: Dict[Tuple, Dict[str, TestSet]] = {}


def _cached_noise_free_sets(name: str, cfg: Config, param_scale: float, sizes: Sizes,
                            horizon: float) -> Dict[str, TestSet]:
    """
    Return :func:`_noise_free_sets`, kept for the last three truths.

    The noise variants of a truth share its simulation; nothing may change the tensors.
    """
    key = (name, cfg.source, param_scale, sizes.test, sizes.tuning, sizes.horizon_scale)
    if key not in _TRUTHS:
        while len(_TRUTHS) >= 3:
            _TRUTHS.pop(next(iter(_TRUTHS)))
        _TRUTHS[key] = _noise_free_sets(cfg, Variant("truth", 0.0, param_scale), sizes,
                                        horizon)
    return _TRUTHS[key]


def output_spread(test_set: TestSet) -> List[float]:
    """Return each output's spread, max - min over the set's noise-free outputs, (m,)."""
    y = test_set.trajectories.y
    return (y.amax(dim=(0, 1)) - y.amin(dim=(0, 1))).tolist()


def make_conditions(name: str, variant: Variant, sizes: Sizes = Sizes(),
                    spread: Optional[List[float]] = None,
                    cfg: Optional[Config] = None) -> Conditions:
    """
    Build every set of configuration ``name`` under ``variant``.

    ``spread`` (m,): the nominal in-domain outputs' spread that the noise is a fraction of
    (computed from the nominal sets when not given).
    """
    cfg = cfg or load_config(config_path(name))
    horizon = cfg.evaluation.horizon * sizes.horizon_scale
    transient = cfg.evaluation.transient * sizes.horizon_scale
    sets = _cached_noise_free_sets(name, cfg, variant.param_scale, sizes, horizon)
    if spread is None:
        spread = output_spread(_cached_noise_free_sets(name, cfg, 1.0, sizes, horizon)
                               ["in_domain"])
    std = [variant.noise_fraction * s for s in spread]
    # A new dict: the noise-free sets are shared with the other variants of this truth.
    sets = {set_name: TestSet(set_name, sets[set_name].x0, sets[set_name].xhat0,
                              _noisy(sets[set_name].trajectories, std, SEED + 100 * k))
            for k, set_name in enumerate(SET_NAMES)}
    perturbed = {k: v for k, v in truth_config(cfg, variant).truth_params.items()}
    return Conditions(name, variant, std, perturbed, sets, horizon, transient, sizes)


def all_conditions(name: str, variants: Sequence[Variant] = VARIANTS, sizes: Sizes = Sizes()
                   ) -> Dict[str, Conditions]:
    """Every variant of one configuration, the noise scaled to the nominal spread."""
    cfg = load_config(config_path(name))
    nominal = make_conditions(name, VARIANTS[0], sizes, cfg=cfg)
    spread = output_spread(nominal.sets["in_domain"])
    return {v.name: nominal if v == VARIANTS[0] else make_conditions(name, v, sizes, spread, cfg)
            for v in variants}


def manifest_entry(conditions: Dict[str, Conditions]) -> Dict[str, Dict]:
    """Return the manifest's record of one configuration: per variant σ, mismatch, hashes."""
    return {v: {"noise_std": c.noise_std, "perturbed": c.perturbed, "hashes": c.hashes()}
            for v, c in conditions.items()}


def read_manifest(path: Path = MANIFEST) -> Dict[str, Dict]:
    """Return the manifest, ``{"sizes": ..., "configs": {config: entry}}``."""
    return json.loads(path.read_text())


def main(argv: Optional[List[str]] = None) -> int:
    """Write (``--write``) or check the manifest of the v2 conditions."""
    parser = argparse.ArgumentParser(prog="python -m experiments.conditions_v2",
                                     description=__doc__.strip().splitlines()[0])
    parser.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=CONFIGS)
    parser.add_argument("--write", type=Path, default=None, metavar="MANIFEST",
                        help=f"write the hashes to this file (the tests read {MANIFEST.name})")
    args = parser.parse_args(argv)
    use_one_intra_op_thread()
    configs = {}
    for name in args.configs:
        configs[name] = manifest_entry(all_conditions(name))
        print(f"{name}: " + ", ".join(f"{v} σ={e['noise_std']}" for v, e in
                                      configs[name].items() if e["noise_std"] and
                                      not VARIANT_BY_NAME[v].mismatch), flush=True)
    if args.write:
        data = {"seed": SEED, "test_count": TEST_COUNT, "tuning_count": TUNING_COUNT,
                "truth_substeps": TRUTH_SUBSTEPS, "configs": configs}
        args.write.write_text(json.dumps(data, indent=1) + "\n")
        print(f"manifest {args.write}")
        return 0
    known = read_manifest()["configs"]
    differ = [(c, v) for c, e in configs.items() for v in e
              if known.get(c, {}).get(v, {}).get("hashes") != e[v]["hashes"]]
    for c, v in differ:
        print(f"differs from {MANIFEST.name}: {c} {v}")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
