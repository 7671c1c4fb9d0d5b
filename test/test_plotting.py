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
