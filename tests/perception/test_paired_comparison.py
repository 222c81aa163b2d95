"""Accuracy intervals and the paired sign test that compares two weights files on the same images."""

import pytest

from perception.paired_comparison import accuracy_interval, paired_sign_test


def test_the_wilson_interval_holds_the_accuracy_and_narrows_with_more_images():
    low, high = accuracy_interval(9, 10)
    assert 0.55 < low < 0.9 < high < 1.0          # Wilson: (0.596, 0.982), not the normal interval's (0.71, 1.09)
    assert accuracy_interval(900, 1000)[1] - accuracy_interval(900, 1000)[0] < 0.05 < high - low
    assert accuracy_interval(0, 5)[0] == pytest.approx(0.0, abs=1e-12)
    for right, n in ((-1, 5), (6, 5), (0, 0)):
        with pytest.raises(ValueError):
            accuracy_interval(right, n)


def test_the_sign_test_counts_only_the_images_where_the_two_files_differ():
    first = {"a": True, "b": True, "c": False, "d": True, "e": False}
    second = {"a": True, "b": False, "c": False, "d": False, "e": True, "only_scored_by_second": True}
    result = paired_sign_test(first, second)
    assert result["images"] == 5 and result["only_first"] == 2 and result["only_second"] == 1
    assert result["p_value"] == pytest.approx(1.0)              # 2 against 1: no evidence either way
    ten_to_none = paired_sign_test({str(i): True for i in range(10)}, {str(i): False for i in range(10)})
    assert ten_to_none["p_value"] == pytest.approx(2 / 2**10)   # both tails of Binomial(10, 1/2)
    assert paired_sign_test({"a": True}, {"a": True})["p_value"] == 1.0
    with pytest.raises(ValueError, match="no scored image"):
        paired_sign_test({"a": True}, {"b": True})
