"""The mutation harness stays in step with the code it mutates (`benchmarks/mutations.py`)."""

import csv
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
from benchmarks import mutations  # noqa: E402

ROOT = mutations.ROOT


def test_every_mutation_applies_to_the_code_as_it_is():
    """A refactor that moves a mutated snippet fails here, not silently in the harness."""
    assert len(mutations.MUTATIONS) >= 12
    assert len({m.name for m in mutations.MUTATIONS}) == len(mutations.MUTATIONS)
    for m in mutations.MUTATIONS:
        with open(os.path.join(ROOT, m.path), encoding="utf-8") as handle:
            assert handle.read().count(m.old) == 1, m.name
        assert m.old != m.new
        assert all(os.path.exists(os.path.join(ROOT, g.split("::")[0])) for g in m.guards), m.name


def test_the_committed_results_kill_every_mutation():
    with open(os.path.join(ROOT, "benchmarks", "results", "mutations.csv")) as handle:
        rows = {r["name"]: r for r in csv.DictReader(handle)}
    assert set(rows) == {m.name for m in mutations.MUTATIONS}
    for name, row in rows.items():
        assert row["killed"] == "True" and row["killed_by"].startswith("tests/"), name
