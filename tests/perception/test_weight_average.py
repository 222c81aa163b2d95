"""The moving average of the weights: its arithmetic, and that training with it leaves the run unchanged."""

from __future__ import annotations

import json
import math

import pytest
import torch

from perception import train
from perception.weight_average import WeightAverage, decay_at
from perception.weights_io import read_weights_file


def test_the_average_follows_the_formula_on_hand_set_weights():
    net = torch.nn.Sequential(torch.nn.Linear(2, 1, bias=False), torch.nn.BatchNorm1d(1))
    with torch.no_grad():
        net[0].weight.fill_(1.0)
    average = WeightAverage(net, decay=0.5, ramp_updates=2)
    expected = 1.0
    for updates, value in enumerate((3.0, 5.0, 7.0), start=1):
        with torch.no_grad():
            net[0].weight.fill_(value)
        net[1].num_batches_tracked += 4
        average.update(net)
        d = decay_at(0.5, updates, 2)
        expected = d * expected + (1 - d) * value
        assert torch.allclose(average.model[0].weight, torch.full((1, 2), expected))
    assert decay_at(0.5, 2, 2) == pytest.approx(0.5 * (1 - math.exp(-1))) and decay_at(0.5, 10**4, 2) == 0.5
    assert average.model[1].num_batches_tracked.item() == 12  # integer buffers are copied, not averaged
    assert not any(p.requires_grad for p in average.model.parameters())
    assert torch.all(net[0].weight == 7.0)  # the trained network is not touched
    with pytest.raises(ValueError, match="decay"):
        WeightAverage(net, decay=1.0, ramp_updates=2)


def _train(data, out, steps, *extra, val_every=2):
    # A narrow network (`--channels 8`): the same training code, about ten times faster than the paper's 32.
    return train.main(["--model", "grconvnet", "--data", str(data), "--out", str(out), "--steps", str(steps),
                       "--batch-size", "2", "--val-every", str(val_every), "--seed", "0", "--workers", "0",
                       "--channels", "8", "--quiet", *extra])


def test_training_with_the_average_keeps_it_and_leaves_the_trained_weights_as_without(tiny_dataset, tmp_path):
    assert _train(tiny_dataset, tmp_path / "plain", 4, val_every=4) == 0
    assert _train(tiny_dataset, tmp_path / "ema", 4, "--ema-decay", "0.9", val_every=4) == 0
    plain, ema = (torch.load(tmp_path / d / "last.pt", weights_only=True) for d in ("plain", "ema"))
    assert all(torch.equal(plain["state_dict"][k], ema["state_dict"][k]) for k in plain["state_dict"])
    averaged = ema["weight_average"]["state_dict"]
    assert ema["weight_average"]["updates"] == 4
    assert not all(torch.equal(averaged[k], ema["state_dict"][k]) for k in averaged)
    metrics = json.loads((tmp_path / "ema" / "metrics.json").read_text())
    assert metrics["ema_decay"] == 0.9
    assert all("raw_grasp_accuracy" in v for v in metrics["validations"])
    best = read_weights_file(tmp_path / "ema" / "best.pt")  # from the one validation, at step 4
    assert metrics["best"]["step"] == 4
    assert all(torch.equal(best["state_dict"][k], averaged[k]) for k in averaged)  # the average, not the trained
    assert "moving average, decay 0.9" in (tmp_path / "ema" / "MODEL_CARD.md").read_text()
    # Resuming continues the average exactly.
    assert _train(tiny_dataset, tmp_path / "r", 2, "--ema-decay", "0.9") == 0
    assert _train(tiny_dataset, tmp_path / "r", 4, "--ema-decay", "0.9", "--resume") == 0
    resumed = torch.load(tmp_path / "r" / "last.pt", weights_only=True)["weight_average"]
    assert resumed["updates"] == 4
    assert all(torch.equal(resumed["state_dict"][k], averaged[k]) for k in averaged)


def test_a_decay_outside_zero_to_one_is_a_usage_error(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        train.parse_args(["--data", str(tmp_path), "--ema-decay", "1"])
    assert exc.value.code == 2 and "--ema-decay" in capsys.readouterr().err
