"""The site says what the code and the committed results say."""

import importlib
import os
import pathlib
import re
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks"))
import report  # noqa: E402


def test_the_performance_section_is_what_report_makes_of_the_results():
    """`python benchmarks/report.py` regenerates it; a hand edit or a stale block fails."""
    with open(report.PAGE, encoding="utf-8") as handle:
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


ROOT = pathlib.Path(__file__).resolve().parents[1]
REFERENCE = re.compile(r"`(jkr_jax(?:\.[A-Za-z_]\w*)+)`")


def _resolves(reference: str) -> bool:
    """A dotted name (jkr_jax.X.Y): the longest importable module prefix, then attributes."""
    parts = reference.split(".")
    for n in range(len(parts), 0, -1):
        try:
            found = importlib.import_module(".".join(parts[:n]))
        except ImportError:
            continue
        for name in parts[n:]:
            if not hasattr(found, name):
                return False
            found = getattr(found, name)
        return True
    return False


def _texts():
    yield from sorted((ROOT / "jkr_jax").rglob("*.py"))
    yield ROOT / "README.md"
    yield from sorted(p for p in (ROOT / "docs").rglob("*.md") if "results" not in p.parts)
    yield from sorted((ROOT / "tests").glob("*.py"))
    yield from sorted((ROOT / "benchmarks").glob("*.py"))


def test_every_dotted_reference_in_the_docs_and_docstrings_resolves():
    """A backticked dotted name of the package in a docstring, the README or a page
    names something that exists: modules move, and the text must follow them."""
    broken = [
        f"{path.relative_to(ROOT)}: {ref}"
        for path in _texts()
        for ref in REFERENCE.findall(path.read_text(encoding="utf-8"))
        if not _resolves(ref)
    ]
    assert broken == []


def test_the_reference_check_catches_a_stale_name():
    assert _resolves("jkr_jax._runtime._buckets.mode_bucket")
    assert not _resolves("jkr_jax._fit.mode_bucket")
    assert not _resolves("jkr_jax._misc")


def test_every_public_name_has_a_page_in_the_api_reference():
    import jkr_jax

    pages = "\n".join(p.read_text(encoding="utf-8") for p in (ROOT / "docs" / "api").glob("*.md"))
    missing = [
        name for name in jkr_jax.__all__ if not re.search(rf"(?<![\w]){re.escape(name)}\b", pages)
    ]
    assert missing == []


def test_the_site_lists_every_page_and_notebook():
    """mkdocs.yml's nav names each page under docs/ and each notebook (a page left out of
    the nav builds, but no reader finds it)."""
    nav = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    pages = [
        p.relative_to(ROOT / "docs").as_posix()
        for p in (ROOT / "docs").rglob("*.md")
        if "results" not in p.parts
    ]
    notebooks = [f"notebooks/{p.name}" for p in (ROOT / "notebooks").glob("*.ipynb")]
    assert [p for p in pages + notebooks if p not in nav] == []
    for notebook in notebooks:  # the site renders the notebooks the tests execute
        assert (ROOT / "docs" / notebook).resolve() == (ROOT / notebook).resolve()
