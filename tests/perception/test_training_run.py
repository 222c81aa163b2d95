"""A training run's outputs: the shipped weights get their model card beside them."""

import json

from perception.training_run import dataset_seed, model_card_path, write_run_outputs


def test_weights_out_gets_the_weights_and_the_card_beside_them(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "best.pt").write_bytes(b"weights")
    shipped = tmp_path / "weights" / "net.pt"
    write_run_outputs(run, metrics={"steps": 3}, history=[{"step": 1}], card="# card\n", weights_out=shipped)
    assert shipped.read_bytes() == b"weights"
    assert model_card_path(shipped) == tmp_path / "weights" / "net.md"
    assert model_card_path(shipped).read_text() == "# card\n" == (run / "MODEL_CARD.md").read_text()
    assert json.loads((run / "metrics.json").read_text()) == {"steps": 3}


def test_the_dataset_seed_comes_from_its_card(tmp_path):
    assert dataset_seed(tmp_path) is None
    (tmp_path / "dataset_card.json").write_text(json.dumps({"config": {"seed": 7}}))
    assert dataset_seed(tmp_path) == 7


def test_the_card_opens_with_the_command_data_seed_steps_and_metrics():
    from perception.training_run import card_summary

    lines = card_summary(command="python -m perception.train --seed 0", data="data/x", data_seed=3, steps=20,
                         metrics="val 50 %")
    rows = {line.split("|")[1].strip(): line.split("|")[2].strip() for line in lines[2:] if line.startswith("|")}
    assert rows == {"command": "`python -m perception.train --seed 0`", "data seed": "3 (`data/x`)", "steps": "20",
                    "metrics": "val 50 %"}


def test_the_shipped_card_states_its_fields_as_front_matter_and_as_json_beside_the_weights(tmp_path):
    from perception.training_run import CARD_FIELDS, card_fields, card_json_path, write_card_fields

    run = tmp_path / "run"
    run.mkdir()
    (run / "best.pt").write_bytes(b"weights")
    shipped = tmp_path / "weights" / "net.pt"
    fields = card_fields(command="python -m perception.train --seed 0", data="data/x", data_seed=3, steps=20,
                         metrics="val 50 %", date="2026-12-14")
    write_run_outputs(run, metrics={}, history=[], card="# card\n", weights_out=shipped, fields=fields)
    assert json.loads(card_json_path(shipped).read_text()) == fields and tuple(fields) == CARD_FIELDS
    text = model_card_path(shipped).read_text()
    assert text.startswith('---\ncommand: "python -m perception.train --seed 0"\n') and text.endswith("---\n\n# card\n")
    # Stating new fields replaces the old front matter; the card's body stays.
    write_card_fields(shipped, {**fields, "steps": 30})
    text = model_card_path(shipped).read_text()
    assert text.count("---\n") == 2 and "steps: 30\n" in text and text.endswith("# card\n")
