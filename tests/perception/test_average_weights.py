"""The uniform average of weights files (`python -m perception.average_weights`)."""

import pytest
import torch

from perception import average_weights
from perception.models import ModelConfig, build_model
from perception.weights_io import load_weights, read_weights_file, save_weights

NARROW = ModelConfig("cegrnet", channels=4)


def _saved(path, seed, config=NARROW, batches=0):
    torch.manual_seed(seed)
    model = build_model(config)
    with torch.no_grad():
        for name, buffer in model.named_buffers():
            if name.endswith("running_var"):
                buffer.uniform_(0.5, 2.0)
            elif name.endswith("num_batches_tracked"):
                buffer.fill_(batches)
    save_weights(path, model, config)
    return model.state_dict()


def test_the_average_is_the_mean_of_every_float_tensor_and_names_its_inputs(tmp_path, capsys):
    states = [_saved(tmp_path / f"{i}.pt", seed=i, batches=10 + i) for i in range(3)]
    out = tmp_path / "soup.pt"
    assert average_weights.main([str(tmp_path / f"{i}.pt") for i in range(3)] + ["--out", str(out)]) == 0
    assert "the average of 3 cegrnet weights files" in capsys.readouterr().out
    model, config, metadata = load_weights(out)
    assert config == NARROW
    soup = model.state_dict()
    for key, value in soup.items():
        if value.is_floating_point():
            expected = (states[0][key].double() + states[1][key].double() + states[2][key].double()) / 3
            assert torch.allclose(value.double(), expected, atol=1e-7), key
        else:
            assert torch.equal(value, states[0][key]), key  # the batch counters: the first file's
    assert any(not torch.equal(soup[k], states[0][k]) for k in soup if soup[k].is_floating_point())
    sha = average_weights.file_sha256(tmp_path / "0.pt")
    assert metadata["average_of"][0] == {"weights": str(tmp_path / "0.pt"), "sha256": sha}
    assert len(metadata["average_of"]) == 3


def test_bad_inputs_are_clear_errors(tmp_path, capsys):
    _saved(tmp_path / "a.pt", seed=0)
    _saved(tmp_path / "b.pt", seed=1)
    _saved(tmp_path / "wide.pt", seed=2, config=ModelConfig("cegrnet", channels=8))
    out = str(tmp_path / "soup.pt")
    assert average_weights.main([str(tmp_path / "a.pt"), str(tmp_path / "wide.pt"), "--out", out]) == 2
    assert "only weights of one architecture can be averaged" in capsys.readouterr().err
    assert average_weights.main([str(tmp_path / "a.pt"), "--out", out]) == 2
    assert "at least two" in capsys.readouterr().err
    assert average_weights.main([str(tmp_path / "a.pt"), str(tmp_path / "a.pt"), "--out", out]) == 2
    assert "named twice" in capsys.readouterr().err
    assert average_weights.main([str(tmp_path / "a.pt"), str(tmp_path / "missing.pt"), "--out", out]) == 2
    assert "no such weights file" in capsys.readouterr().err
    assert not (tmp_path / "soup.pt").exists()
    assert average_weights.main([str(tmp_path / "a.pt"), str(tmp_path / "b.pt"), "--out", out]) == 0
    with pytest.raises(SystemExit):  # an existing output is not overwritten without --force
        average_weights.main([str(tmp_path / "a.pt"), str(tmp_path / "b.pt"), "--out", out])
    with pytest.raises(SystemExit):
        average_weights.main([str(tmp_path / "a.pt"), str(tmp_path / "b.pt"), "--out", str(tmp_path / "a.pt"), "--force"])
    assert read_weights_file(tmp_path / "a.pt")["metadata"] == {}
