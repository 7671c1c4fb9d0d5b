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

"""The shipped models and the configuration each is run with (shared by the tests)."""
from pathlib import Path
from typing import List, Tuple

from experiments.reproduction import PAPER_MODELS, PRESETS
from nn_smo_ros.config import Config, load_config
from nn_smo_ros.core.model_file import load_model, trained_settings

REPO = Path(__file__).resolve().parent.parent
#: Where the gain networks are shipped (observer.mode nn / nn_smc): the best configuration
#: found for the paper's design before the learned Riccati gain (issue 17) became the default.
GAIN_NETWORK_MODELS = Path("models") / "gain_network"
#: (models folder, overrides on the configuration files): the configurations' own models
#: (the files as they are: the learned Riccati gains), the gain networks (each run as it
#: was trained, ``trained_settings``) and the paper's set-up. Each model's documented
#: evaluation lies beside it (``<model>_eval.json``).
SHIPPED = ((Path("models"), {}), (GAIN_NETWORK_MODELS, None), (PAPER_MODELS, PRESETS["paper"]))


def shipped_models() -> List[Tuple[Path, Config, Path]]:
    """(model file, its configuration, its documented evaluation) per shipped model, once."""
    found = {}
    for models, overrides in SHIPPED:
        for config in sorted((REPO / "config").glob("*.yaml")):
            name = load_config(config, overrides=overrides or {})["observer.model"]
            # A configuration may name a file of another folder (the tanks' gain networks).
            path = REPO / models / (name if models == Path("models") else Path(name).name)
            if name and path.is_file() and path not in found:
                settings = trained_settings(load_model(path)[1]) if overrides is None \
                    else overrides
                cfg = load_config(config, overrides={**settings, "observer.model": str(path)})
                found[path] = (path, cfg, path.with_name(f"{path.stem}_eval.json"))
    return list(found.values())


def model_id(path: Path) -> str:
    """Return a test id: 'paper/x', 'gain_network/x' or 'x'."""
    return str(path.relative_to(REPO / "models").with_suffix(""))
