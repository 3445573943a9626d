"""The CI accuracy regression: the fixed set (binpick/accuracy.py) against its committed
baseline. Fails when a part's AR drops by more than the tolerance, printing every per-stage
number that changed; refresh the baseline deliberately with ``binpick accuracy --refresh``."""

import json

import pytest

from binpick.accuracy import SET, TOLERANCE, baseline_path, compare, run_set


def test_accuracy_has_not_dropped_against_the_baseline(tmp_path, default_trees):
    from sim.backend import mitsuba

    baseline = json.loads(baseline_path().read_text())
    if baseline.get("variant") not in (None, mitsuba()[1]):
        pytest.skip(f"the baseline was rendered with {baseline['variant']}, this machine renders with {mitsuba()[1]}")
    # the trees compiled as run_set compiles them, shared with the other tests
    now = run_set(tmp_path, trees={name: default_trees[name] for name, _ in SET})
    failures, changes = compare(now, baseline)
    print("\n".join(["changed since the baseline:"] + changes if changes else ["nothing changed"]))
    assert not failures, f"AR dropped by more than {TOLERANCE}: {failures}; changed: {changes}"
    assert set(now["parts"]) == set(baseline["parts"])


def test_compare_names_a_drop_and_every_change():
    base = {"parts": {"a": {"AR": 0.5, "correct": 4}}}
    failures, changes = compare({"parts": {"a": {"AR": 0.4, "correct": 3}}}, base)
    assert failures == ["a: AR 0.500 -> 0.4, a drop over 0.05"]
    assert changes == ["a AR: 0.5 -> 0.4", "a correct: 4 -> 3"]
    assert compare({"parts": {"a": {"AR": 0.47, "correct": 4}}}, base)[0] == []  # within the tolerance
    assert compare({"parts": {}}, base)[0] == ["a: not in this run"]
