"""The held-out benchmark keeps what tuned the defaults apart from what only measures them."""

from benchmarks.heldout import HELDOUT, TUNING, object_set
from pipeline.objects.catalogue import _catalogue


def test_sets_are_disjoint_and_hold_no_paper_object_but_the_drill():
    paper = set(_catalogue()["paper_objects"])
    assert not set(TUNING) & set(HELDOUT)
    assert not paper & set(HELDOUT)
    assert paper & set(TUNING) == {"power_drill"}


def test_a_paper_object_run_beside_them_is_in_neither_median():
    assert object_set("lemon") == "heldout"
    assert object_set("banana") == "tuning"
    assert object_set("mug") == "other"
