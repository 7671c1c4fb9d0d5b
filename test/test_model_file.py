"""Model files: export -> load round trip, metadata validation, refusal of bad files."""
import json
import warnings

import pytest
import torch

from nn_smo_ros.core import (GainNetwork, ModelFileError, ModelMismatchError, build_metadata,
                             check_model, gain_network_from_model, load_model, make_plant,
                             save_model)
from nn_smo_ros.core.model_file import sha256_of


@pytest.fixture()
def trained(tmp_path):
    plant = make_plant("three_tank")
    torch.manual_seed(0)
    net = GainNetwork(3, 1, 2, features=("t", "u", "y", "s"), hidden_width=16).double()
    with torch.no_grad():
        net.feature_mean.copy_(torch.arange(net.in_dim, dtype=torch.float64))
    meta = build_metadata(plant, net, 0.1, "euler", {"k0": 5.0, "alpha": 0.01},
                          {"best_loss": 1.5e-3})
    path = save_model(net, meta, tmp_path / "tank.pt")
    return plant, net, meta, path


def test_round_trip_reproduces_outputs_exactly(trained):
    plant, net, meta, path = trained
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)  # the jit warning is filtered for us
        module, loaded_meta = load_model(path)
    g = torch.Generator().manual_seed(2)
    args = (torch.rand(9, 1, generator=g, dtype=torch.float64), torch.rand(9, 2, generator=g, dtype=torch.float64),
            torch.rand(9, 1, generator=g, dtype=torch.float64), torch.rand(9, 1, generator=g, dtype=torch.float64),
            torch.rand(9, 3, generator=g, dtype=torch.float64))
    with torch.no_grad():
        assert torch.equal(module(*args), net(*args))
        assert torch.equal(gain_network_from_model(module, loaded_meta)(*args), net(*args))
    assert loaded_meta == json.loads(json.dumps(meta))
    assert loaded_meta["plant"]["name"] == "three_tank" and loaded_meta["dt"] == 0.1
    assert loaded_meta["gain_network"]["features"] == ["t", "u", "y", "s"]
    check_model(loaded_meta, plant, 0.1, "euler")


def test_mismatched_model_is_refused_with_what_differs(trained):
    _, _, meta, path = trained
    with pytest.raises(ModelMismatchError) as err:
        check_model(meta, make_plant("rossler"), 0.01, "rk4")
    text = str(err.value)
    for part in ("plant: model 'three_tank', configured 'rossler'", "dt: model 0.1 s, configured 0.01 s",
                 "integrator: model 'euler', configured 'rk4'", "p: model 2, configured 0"):
        assert part in text
    with pytest.raises(ModelMismatchError, match="plant parameter S_T: model 0.0154, configured 0.02"):
        check_model(meta, make_plant("three_tank", params={"S_T": 0.02}), 0.1, "euler")


@pytest.mark.filterwarnings("ignore:`torch.jit:DeprecationWarning")
def test_bad_files_are_refused(tmp_path, trained):
    with pytest.raises(ModelFileError, match="does not exist"):
        load_model(tmp_path / "missing.pt")
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"not a zip archive at all")
    with pytest.raises(ModelFileError, match="not a readable TorchScript archive"):
        load_model(garbage)
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(trained[3].read_bytes()[:2000])
    with pytest.raises(ModelFileError, match="not a readable TorchScript archive"):
        load_model(truncated)
    plain = tmp_path / "plain.pt"
    torch.jit.save(torch.jit.script(torch.nn.Linear(2, 2)), str(plain))
    with pytest.raises(ModelFileError, match="carries no nn_smo_ros gain-network metadata"):
        load_model(plain)


def test_sha256_is_checked(trained):
    path = trained[3]
    load_model(path, sha256_of(path))
    with pytest.raises(ModelFileError, match="has SHA-256 .* but the configuration expects 00ff"):
        load_model(path, "00ff")


def test_failed_save_keeps_the_existing_model(trained, monkeypatch):
    _, net, meta, path = trained
    before = path.read_bytes()

    def broken_save(*args, **kwargs):
        raise OSError("disk full")
    monkeypatch.setattr(torch.jit, "save", broken_save)
    with pytest.raises(OSError, match="disk full"):
        save_model(net, meta, path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in path.parent.iterdir()) == ["tank.pt"]  # no temporary left
