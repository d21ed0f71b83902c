"""The README says what the committed results say."""

import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks"))
import report  # noqa: E402


def test_the_performance_section_is_what_report_makes_of_the_results():
    """`python benchmarks/report.py` regenerates it; a hand edit or a stale block fails."""
    with open(report.README, encoding="utf-8") as handle:
        text = handle.read()
    assert text.count(report.START) == 1 and text.count(report.END) == 1
    block = report.START + text.split(report.START, 1)[1].split(report.END, 1)[0] + report.END
    generated = report.section()
    if block != generated:
        ours, theirs = block.splitlines(), generated.splitlines()
        first = next(
            (i for i, (a, b) in enumerate(zip(ours, theirs)) if a != b), min(len(ours), len(theirs))
        )
        raise AssertionError(
            f"README line {first} of the block differs from benchmarks/results/ "
            f"(run python benchmarks/report.py):\n  README: {ours[first : first + 1]}\n"
            f"  results: {theirs[first : first + 1]}"
        )
