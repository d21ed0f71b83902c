"""Regenerate the bundled datasets: ``python -m jkr_jax.data._make [--out DIR] [--force]``.

Deterministic (NumPy seed 0 per file); see ``README.md`` for what each file is.
"""

import argparse
import os

import jax
import numpy as np

import jkr_jax as jj

from .. import io
from . import DATASETS, DMA_SETTING, JKR_SETTING, PEEL_SETTING, TRUTH


def adhesion_table(seed: int = 0) -> dict:
    """The G(V) points of ``adhesion.csv``."""
    truth = jj.Prony(c=np.asarray(TRUTH["c"]), tau=np.asarray(TRUTH["tau"]))
    V = np.logspace(-7, 1, 20)
    rng = np.random.default_rng(seed)
    rows = {"velocity": [], "G": [], "contact": [], "sigma": []}
    for contact in ("receding", "growing"):
        g = np.asarray(jj.g_eff(truth, V, eps_inf=TRUTH["eps_inf"], contact=contact))
        G = TRUTH["w"] * g * (1 + 0.025 * rng.standard_normal(V.size))
        rows["velocity"] += list(V)
        rows["G"] += list(G)
        rows["contact"] += [contact] * V.size
        rows["sigma"] += list(0.025 * G)
    return rows


def peel_table(seed: int = 0) -> dict:
    truth = jj.Prony(c=np.asarray(TRUTH["c"]), tau=np.asarray(TRUTH["tau"]))
    v = np.logspace(-7, -1, 13)
    one_minus_cos = 1.0 - np.cos(np.deg2rad(PEEL_SETTING["angle"]))
    V = v / one_minus_cos
    G = TRUTH["w"] * np.asarray(jj.g_eff(truth, V, eps_inf=TRUTH["eps_inf"]))
    F = G * PEEL_SETTING["width"] / one_minus_cos
    F *= 1 + 0.02 * np.random.default_rng(seed).standard_normal(F.size)
    return {"crosshead_speed": v, "force": F}


def jkr_table(duration: float, seed: int = 0) -> dict:
    s = JKR_SETTING
    material = jj.ThreeElement(k=s["k"], T=s["T"], E_inf=s["E_inf"])
    times = [0.0, 0.4 * duration, 0.6 * duration, duration]
    delta = [-1e-6, 6e-6, 6e-6, -12e-6]
    res = jj.jkr_cycle(
        material, times, delta, control="displacement", R=s["R"], w=s["w"], eps_inf=s["eps_inf"]
    )
    rng = np.random.default_rng(seed)
    c = res.radius > 0  # the record of the camera while in contact
    a = res.radius[c] * (1 + 1e-4 * rng.standard_normal(c.sum()))
    F = res.force[c] + 1e-4 * np.abs(res.force[c]).max() * rng.standard_normal(c.sum())
    return {"time": res.time[c], "penetration": res.penetration[c], "radius": a, "force": F}


def _truth():
    return jj.Prony(c=np.asarray(TRUTH["c"]), tau=np.asarray(TRUTH["tau"]), E_inf=TRUTH["E_inf"])


def _moduli(omega, rng, clean=None):
    """Noisy storage and loss moduli (2 %); the clean ones are appended to ``clean``."""
    out = []
    for fn in (jj.storage_modulus, jj.loss_modulus):
        exact = np.asarray(fn(_truth(), omega, modulus="E", poisson=DMA_SETTING["poisson"]))
        out.append(exact * (1 + 0.02 * rng.standard_normal(omega.size)))
        if clean is not None:
            clean.append(exact)
    return out


def dma_table(seed: int = 0) -> dict:
    """The master curve of ``dma.csv`` (at T_ref), with its standard uncertainties."""
    omega = np.logspace(-3, 8, 56)
    clean = []
    storage, loss = _moduli(omega, np.random.default_rng(seed), clean)
    return {
        "f": omega / (2 * np.pi),
        "E_stor": storage,
        "E_loss": loss,
        "sigma_storage": 0.02 * clean[0],
        "sigma_loss": 0.02 * clean[1],
    }


def dma_sweeps_table(seed: int = 0) -> dict:
    """The sweeps of ``dma_sweeps.csv``: measured at T, the master curve at omega a_T."""
    rng = np.random.default_rng(seed)
    f = np.logspace(-2, 2, 21)
    s = DMA_SETTING
    rows = {"f": [], "E_stor": [], "E_loss": [], "T": [], "Set": []}
    for i, T in enumerate(np.arange(-20.0, 41.0, 10.0)):
        a = 10.0 ** jj.wlf_shift(T, s["C1"], s["C2"], s["T_ref"])
        storage, loss = _moduli(2 * np.pi * f * a, rng)
        rows["f"] += list(f)
        rows["E_stor"] += list(storage)
        rows["E_loss"] += list(loss)
        rows["T"] += [T] * f.size
        rows["Set"] += [i] * f.size
    return rows


UNITS = {
    "adhesion.csv": "velocity m/s, G J/m^2, contact receding|growing, sigma J/m^2",
    "peel.csv": "crosshead_speed m/s, force N",
}


def make(name: str) -> tuple[dict, list[str]]:
    if name == "adhesion.csv":
        table = adhesion_table()
    elif name == "peel.csv":
        table = peel_table()
    else:
        table = jkr_table(float(name.removeprefix("jkr_cycle_").removesuffix("s.csv")))
    units = UNITS.get(name, "time s, penetration m, radius m, force N (compression > 0)")
    if name.startswith("jkr"):
        setting = JKR_SETTING
    else:
        setting = TRUTH | (PEEL_SETTING if name == "peel.csv" else {})
    material = ", ".join(f"{key} = {value}" for key, value in setting.items())
    return table, [DATASETS[name], material, units, "made by python -m jkr_jax.data._make"]


def _comments(name):
    setting = ", ".join(f"{k} = {v}" for k, v in (TRUTH | DMA_SETTING).items())
    return [DATASETS[name], setting, "made by python -m jkr_jax.data._make"]


def rheometer_text(name: str) -> str:
    """The text of ``dma.csv`` or ``dma_sweeps.csv`` as `main` writes it."""
    table = dma_table() if name == "dma.csv" else dma_sweeps_table()
    return io.dma_table_text(table, comments=_comments(name))


def write_rheometer_files(out, force):
    for name in ("dma.csv", "dma_sweeps.csv"):
        io.write_atomically(os.path.join(out, name), rheometer_text(name), force=force)
        print("wrote", name)
    relax = jj.creep_to_relaxation(_truth(), modulus="E", poisson=DMA_SETTING["poisson"])
    io.write_prony(
        relax, os.path.join(out, "rubber_prony.inp"), format="abaqus", force=force,
        comments=_comments("rubber_prony.inp"),
    )  # fmt: skip
    print("wrote rubber_prony.inp")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default=os.path.dirname(__file__))
    parser.add_argument("--force", action="store_true")
    args = parser.parse_args(argv)
    jax.config.update("jax_enable_x64", True)
    for name in [n for n in DATASETS if not n.startswith(("dma", "rubber"))]:
        table, comments = make(name)
        io.write_table(os.path.join(args.out, name), table, comments=comments, force=args.force)
        print("wrote", name)
    write_rheometer_files(args.out, args.force)


if __name__ == "__main__":
    main()
