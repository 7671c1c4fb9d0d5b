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

"""Figures: compact palette PNGs, and the same file when drawn again."""
from PIL import Image

from nn_smo_ros.plotting import plot_loss_curve


def test_figures_are_palette_pngs_drawn_again_byte_for_byte(tmp_path):
    history = [{"step": k, "loss": 1.0 / (k + 1), "phase": "adam"} for k in range(50)]
    first = plot_loss_curve(history, tmp_path / "a" / "loss.png", "loss")
    second = plot_loss_curve(history, tmp_path / "b" / "loss.png", "loss")
    image = Image.open(first)
    assert image.format == "PNG" and image.mode == "P" and image.size[0] > 400
    assert len(image.getcolors(256)) > 2  # drawn: more than a blank page
    assert first.read_bytes() == second.read_bytes()
