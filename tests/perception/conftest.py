"""Fixtures shared by the perception tests."""

from __future__ import annotations

import pytest

from cell.dataset.generate import DatasetConfig, run


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory):
    """Eight small cell scenes (320 x 240, dataset seed 11), made once per test run; tests only read them."""
    out = tmp_path_factory.mktemp("grasp_nets") / "data"
    run(DatasetConfig(out=str(out), scenes=8, seed=11, width_px=320, height_px=240), progress=False)
    return out
