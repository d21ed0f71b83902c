import os
import stat

import numpy as np
import pytest

import jkr_jax as jj
from jkr_jax import data, io
from jkr_jax.data import _make

MODELS = [
    jj.ThreeElement(k=0.05, T=2.0, E_inf=3e6),
    jj.Prony(c=np.array([0.2, 0.5]), tau=np.array([1e-4, 1.0]), E_inf=1e6),
    jj.LogNormalSpectrum(c=np.array([0.9]), tau=np.array([1e-2]), sigma=np.array([2.0])),
    jj.PowerLaw(k=0.01, T=1e-3, n=0.4),
]


@pytest.mark.parametrize("model", MODELS, ids=lambda m: type(m).__name__)
def test_model_json_round_trip_gives_the_same_creep_function(model, tmp_path):
    path = tmp_path / "m.json"
    io.save_model(model, path)
    back = io.load_model(path)
    assert type(back) is type(model)
    t = np.logspace(-6, 3, 11)
    np.testing.assert_array_equal(jj.phi(back, t), jj.phi(model, t))


def test_model_from_dict_names_the_bad_value():
    with pytest.raises(ValueError, match="'model' must be one of"):
        io.model_from_dict({"model": "Maxwell"})
    with pytest.raises(ValueError, match="unknown field"):
        io.model_from_dict({"model": "ThreeElement", "k": 0.1, "T": 1.0, "tau": 3})
    with pytest.raises(ValueError, match=r"k"):  # the model's own check
        io.model_from_dict({"model": "ThreeElement", "k": 1.5, "T": 1.0})


def test_atomic_writes_refuse_to_overwrite_and_keep_the_usual_mode(tmp_path):
    path = tmp_path / "a.csv"
    io.write_table(path, {"x": [1.0, 2.0], "label": ["a", "b"]}, comments=["units"])
    assert path.read_text() == "# units\nx,label\n1,a\n2,b\n"
    mode = stat.S_IMODE(os.stat(path).st_mode)
    umask = os.umask(0)
    os.umask(umask)
    assert mode == 0o666 & ~umask
    with pytest.raises(FileExistsError, match="exists"):
        io.write_table(path, {"x": [3.0]})
    assert path.read_text().endswith("2,b\n")
    io.write_table(path, {"x": [3.0]}, force=True)
    assert path.read_text() == "x\n3\n"
    with pytest.raises(FileNotFoundError, match="does not exist"):
        io.write_atomically(tmp_path / "no" / "such.csv", "x")
    assert sorted(os.listdir(tmp_path)) == ["a.csv"]  # no temporary file left behind
    with pytest.raises(ValueError, match="unequal length"):
        io.table_text({"a": [1.0], "b": [1.0, 2.0]})


def test_read_adhesion_accepts_comments_case_and_optional_sigma(tmp_path):
    path = tmp_path / "d.csv"
    path.write_text(
        "# my test\nvelocity, G ,contact,extra\n1e-3,0.1, Receding ,x\n\n2e-3,0.05,growing,y\n"
    )
    table = io.read_adhesion(path)
    np.testing.assert_array_equal(table["velocity"], [1e-3, 2e-3])
    assert list(table["contact"]) == ["receding", "growing"] and table["sigma"] is None
    path.write_text("velocity,G,contact,sigma\n1e-3,0.1,receding,0\n")
    with pytest.raises(ValueError, match="line 2, column 'sigma': must be positive"):
        io.read_adhesion(path)
    path.write_text("velocity,G,contact\n1e-3,nan,receding\n")
    with pytest.raises(ValueError, match="not finite"):
        io.read_adhesion(path)


def _same_table(new: str, old: str) -> None:
    """The same CSV text up to 1e-12 relative in numbers, comments, header and labels
    exactly.  Not bit for bit: NumPy releases round ``logspace`` differently in the
    last bit, and the dwell-time solve is exact to its tolerance (about 1e-13
    relative), not to the bit (a batch of 1024 velocities takes another path)."""
    new_lines, old_lines = new.splitlines(), old.splitlines()
    assert len(new_lines) == len(old_lines)
    for a, b in zip(new_lines, old_lines):
        if a.startswith("#") or a == b:
            assert a == b
            continue
        for x, y in zip(a.split(","), b.split(","), strict=True):
            try:
                assert abs(float(x) - float(y)) <= 1e-12 * abs(float(y)), (a, b)
            except ValueError:
                assert x == y, (a, b)


def test_bundled_datasets_are_documented_and_reproducible():
    readme = (data.path("adhesion.csv").parent / "README.md").read_text()
    for name, note in data.DATASETS.items():
        assert data.path(name).exists() and name in readme
        marker = "**" if name.endswith(".inp") else "#"  # the format's own comments
        with open(data.path(name)) as handle:
            assert handle.readline().strip() == f"{marker} {note}"  # provenance in the file
    with pytest.raises(ValueError, match="no bundled dataset"):
        data.path("nope.csv")
    for name in ("adhesion.csv", "peel.csv"):  # the cheap ones: regenerated
        table, comments = _make.make(name)
        _same_table(io.table_text(table, comments), data.path(name).read_text())
    for name in ("dma.csv", "dma_sweeps.csv"):
        _same_table(_make.rheometer_text(name), data.path(name).read_text())
