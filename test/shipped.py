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

REPO = Path(__file__).resolve().parent.parent
#: (models folder, overrides on the configuration files): the best configuration found (the
#: files as they are) and the paper's set-up. Each model's documented evaluation lies beside
#: it (``<model>_eval.json``).
SHIPPED = ((Path("models"), {}), (PAPER_MODELS, PRESETS["paper"]))


def shipped_models() -> List[Tuple[Path, Config, Path]]:
    """(model file, its configuration, its documented evaluation) per shipped model."""
    found = []
    for models, overrides in SHIPPED:
        for config in sorted((REPO / "config").glob("*.yaml")):
            cfg = load_config(config, overrides=overrides)
            name = cfg["observer.model"]
            if name and (REPO / models / name).is_file():
                found.append((REPO / models / name, cfg,
                              REPO / models / f"{Path(name).stem}_eval.json"))
    return found


def model_id(path: Path) -> str:
    """Return a test id: 'paper/x' or 'x'."""
    return str(path.relative_to(REPO / "models").with_suffix(""))
