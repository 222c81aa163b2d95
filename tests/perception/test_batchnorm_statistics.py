"""Re-estimating BatchNorm statistics (perception.batchnorm_statistics) and training's --bn-images and --keep last."""

from __future__ import annotations

import json

import pytest
import torch

from perception import train
from perception.batchnorm_statistics import reestimate_batchnorm
from perception.experiment_data import dataset_parts, read_part
from perception.grasp_dataset import GraspDataset, collate_grasp_batch
from perception.models import ModelConfig, build_model


def test_the_statistics_are_the_average_over_the_batches_and_nothing_else_changes():
    net = torch.nn.Sequential(torch.nn.Conv2d(1, 2, 1), torch.nn.BatchNorm2d(2))
    weights_before = {k: v.clone() for k, v in net.state_dict().items() if "running" not in k and "num_batches" not in k}
    net.eval()
    g = torch.Generator().manual_seed(0)
    batches = [torch.randn(4, 1, 3, 3, generator=g) * (i + 1) + i for i in range(3)]
    assert reestimate_batchnorm(net, batches) == 12
    with torch.no_grad():
        conv_out = [net[0](b) for b in batches]
    mean = torch.stack([c.mean(dim=(0, 2, 3)) for c in conv_out]).mean(0)
    var = torch.stack([c.var(dim=(0, 2, 3), unbiased=True) for c in conv_out]).mean(0)
    assert torch.allclose(net[1].running_mean, mean, atol=1e-6)
    assert torch.allclose(net[1].running_var, var, atol=1e-5)
    assert not net.training and net[1].momentum == 0.1  # mode and momentum restored
    assert all(torch.equal(net.state_dict()[k], v) for k, v in weights_before.items())
    # The same batches again give the same statistics: nothing of the old ones is left.
    first = net[1].running_mean.clone()
    reestimate_batchnorm(net, batches)
    assert torch.equal(net[1].running_mean, first)
    with pytest.raises(ValueError, match="no batches"):
        reestimate_batchnorm(net, [])
    assert torch.equal(net[1].running_mean, first)  # left as it was


#: A narrow network (`--channels`): the same training code, about ten times faster than the paper's 32.
CHANNELS = 8


def _train(data, out, *extra):
    # fp32 on every host: precision auto would train on the bf16 fast path where the CPU has bf16, and the test's own
    # re-estimation below, in fp32, would then differ from the training's by bf16 rounding.
    return train.main(["--model", "grconvnet", "--data", str(data), "--out", str(out), "--steps", "4",
                       "--batch-size", "2", "--val-every", "2", "--seed", "0", "--workers", "0", "--channels", str(CHANNELS),
                       "--precision", "fp32", "--quiet", *extra])


def test_training_keeps_the_last_checkpoint_with_statistics_of_its_own_weights(tiny_dataset, tmp_path):
    assert _train(tiny_dataset, tmp_path / "run", "--bn-images", "4", "--keep", "last") == 0
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["best"]["step"] == 4 and metrics["keep"] == "last" and metrics["bn_images"] == 4
    best = torch.load(tmp_path / "run" / "best.pt", weights_only=True)["state_dict"]
    last = torch.load(tmp_path / "run" / "last.pt", weights_only=True)["state_dict"]
    assert all(torch.equal(best[k], last[k]) for k in best)
    # The kept statistics are those of the kept weights on the first 4 training images, unaugmented.
    model = build_model(ModelConfig(name="grconvnet", channels=CHANNELS))
    model.load_state_dict(best)
    lazy, parts = dataset_parts(tiny_dataset, split_seed=0)
    images = GraspDataset(read_part(lazy, parts["train"][:4], what="train", progress=False), train=False)
    reestimate_batchnorm(model, (collate_grasp_batch([images[i], images[i + 1]])["input"] for i in (0, 2)))
    running = [k for k in best if k.endswith("running_mean") or k.endswith("running_var")]
    assert running and all(torch.allclose(model.state_dict()[k], best[k], rtol=1e-5, atol=1e-6) for k in running)
    # Without the re-estimation the training's own running statistics are kept: they differ.
    assert _train(tiny_dataset, tmp_path / "plain", "--keep", "last") == 0
    plain = torch.load(tmp_path / "plain" / "best.pt", weights_only=True)["state_dict"]
    assert not all(torch.allclose(plain[k], best[k]) for k in running)
    assert "BatchNorm statistics re-estimated on 4" in (tmp_path / "run" / "MODEL_CARD.md").read_text()


def test_bad_bn_images_are_clear_errors(tiny_dataset, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        train.parse_args(["--data", str(tmp_path), "--bn-images", "3", "--batch-size", "2"])
    assert exc.value.code == 2 and "multiple of --batch-size" in capsys.readouterr().err
    assert _train(tiny_dataset, tmp_path / "many", "--bn-images", "1000") == 2
    assert "only" in capsys.readouterr().err
