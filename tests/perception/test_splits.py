"""Splits: every image in exactly one part, no object in two parts, the same parts for the same seed."""

import pytest

from perception.splits import image_wise_split, object_wise_split


def test_an_image_wise_split_covers_every_image_once_in_the_asked_proportions():
    train, val, test = image_wise_split(100, fractions=(0.7, 0.2, 0.1), seed=4)
    assert (len(train), len(val), len(test)) == (70, 20, 10)
    assert sorted(train + val + test) == list(range(100))
    assert not set(train) & set(test) and not set(train) & set(val) and not set(val) & set(test)


def test_an_image_wise_split_is_the_same_for_a_seed_and_differs_for_another():
    assert image_wise_split(50, seed=1) == image_wise_split(50, seed=1)
    assert image_wise_split(50, seed=1) != image_wise_split(50, seed=2)
    assert image_wise_split(50, seed=1)[1] != list(range(45, 50))  # shuffled, not cut in file order


def test_an_object_wise_split_never_puts_an_object_in_train_and_test():
    keys = [f"obj{i % 13}" for i in range(130)]  # 13 objects, 10 images each, interleaved
    train, test = object_wise_split(keys, fractions=(0.8, 0.2), seed=0)
    assert sorted(train + test) == list(range(130))
    assert {keys[i] for i in train}.isdisjoint({keys[i] for i in test})
    assert len({keys[i] for i in test}) == round(0.2 * 13)


def test_an_object_wise_split_is_the_same_for_a_seed_whatever_order_the_objects_come_in():
    keys = [f"obj{i % 7}" for i in range(70)]
    a = object_wise_split(keys, seed=3)
    assert a == object_wise_split(keys, seed=3)
    reordered = list(reversed(keys))
    b = object_wise_split(reordered, seed=3)
    assert {reordered[i] for i in b[1]} == {keys[i] for i in a[1]}
    assert any(object_wise_split(keys, seed=s)[1] != a[1] for s in range(4, 10))


def test_object_wise_splits_refuse_images_without_an_object_key():
    with pytest.raises(ValueError, match="no object key"):
        object_wise_split(["a", None, "b"])


def test_fractions_must_sum_to_one():
    with pytest.raises(ValueError, match="sum to 1"):
        image_wise_split(10, fractions=(0.5, 0.2))
