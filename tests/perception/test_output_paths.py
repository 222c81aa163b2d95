"""Output paths are checked when the arguments are read: a path that cannot be written is a usage error."""

import argparse

import pytest

from perception import evaluate
from perception.output_paths import writable_directory, writable_file


def test_new_paths_in_writable_folders_pass_and_nothing_is_made(tmp_path):
    assert writable_directory(str(tmp_path / "a" / "b")) == tmp_path / "a" / "b"
    assert writable_file(str(tmp_path / "c" / "x.json")) == tmp_path / "c" / "x.json"
    (tmp_path / "old.json").write_text("{}")
    assert writable_file(str(tmp_path / "old.json")) == tmp_path / "old.json"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.json"]


def test_paths_under_a_file_or_naming_a_folder_are_refused(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    with pytest.raises(argparse.ArgumentTypeError, match="is not a folder"):
        writable_directory(str(blocker / "run"))
    with pytest.raises(argparse.ArgumentTypeError, match="is not a folder"):
        writable_file(str(blocker / "sub" / "x.json"))
    with pytest.raises(argparse.ArgumentTypeError, match="it is a folder"):
        writable_file(str(tmp_path))


def test_a_command_refuses_an_unwritable_json_path_before_any_work(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    with pytest.raises(SystemExit) as exit_info:
        evaluate.main(["--weights", "nowhere.pt", "--data", "nowhere", "--split", "all",
                       "--json", str(blocker / "results.json")])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and "argument --json: cannot write" in err and "Traceback" not in err
