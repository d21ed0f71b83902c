"""Write the instrument-format fixtures of ``tests/data`` (run from the repository root:
``python tests/data/_make.py``).  Each holds the moduli of `MATERIAL` (a known Prony
series, shear modulus G = E/3) in one instrument's layout, with the quirks real exports
have: readings that wander within a sweep, sweeps recorded high to low, repeated
frequencies, units in names or rows.  The tests read them back against `MATERIAL`.
``pyvisco_freq_user_raw.csv`` is not made here: it is pyvisco's own file (README.md).
"""

import math
import os

import numpy as np

import jkr_jax as jj

HERE = os.path.dirname(os.path.abspath(__file__))
MATERIAL = {"c": [0.3, 0.4, 0.25], "tau": [1e-5, 1e-2, 10.0], "E_inf": 1e6}
# the sweeps' set points, and the WLF shift to 150 °C (a_T scales the frequency)
SET_POINTS = (130.0, 150.0, 170.0)
C1, C2, T_REF = 8.86, 101.6, 150.0


def model():
    return jj.Prony(
        c=np.asarray(MATERIAL["c"]), tau=np.asarray(MATERIAL["tau"]), E_inf=MATERIAL["E_inf"]
    )


def log_shift(T):
    return -C1 * (T - T_REF) / (C2 + T - T_REF)


def shear(omega, T=T_REF):
    """G′, G″ (Pa) of `MATERIAL` at ``omega`` (rad/s) and temperature ``T`` (°C)."""
    reduced = np.asarray(omega) * 10.0 ** log_shift(T)
    m = model()
    storage = np.asarray(jj.storage_modulus(m, reduced, modulus="G"))
    loss = np.asarray(jj.loss_modulus(m, reduced, modulus="G"))
    return storage, loss


def _write(name, text):
    with open(os.path.join(HERE, name), "w", encoding="utf-8", newline="") as handle:
        handle.write(text)


def trios():
    """TRIOS's text export: two frequency sweeps high to low, with wandering readings."""
    rows = [
        "Filename\tPI_sweeps.tri",
        "Instrument serial number\t5343-0000",
        "Instrument name\tDHR-2",
        "Operator\tfixture",
        "Procedure name\tFrequency sweeps 130-170 °C",
        "Geometry name\t25 mm parallel plate",
        "",
    ]
    rng = np.random.default_rng(1)
    omega = np.logspace(math.log10(628.3), -1, 20)  # high to low, as TRIOS sweeps
    for T in SET_POINTS:
        storage, loss = shear(omega, T)
        measured = T + rng.uniform(-0.03, 0.03, omega.size)
        rows += [
            "[step]",
            f"Frequency sweep ({T:.1f} °C)",
            f"Number of points\t{omega.size}",
            "Variables\tAngular frequency\tStorage modulus\tLoss modulus\ttan(delta)"
            "\tTemperature\tStep time",
            "Units\trad/s\tPa\tPa\t\t°C\ts",
        ]
        for i in range(omega.size):
            rows.append(
                f"Data point {i + 1}\t{omega[i]:.6g}\t{storage[i]:.9g}\t{loss[i]:.9g}"
                f"\t{loss[i] / storage[i]:.6g}\t{measured[i]:.3f}\t{12.5 * (i + 1):.1f}"
            )
        rows.append("")
    _write("trios_frequency_sweeps.txt", "\n".join(rows))


def rheocompass():
    """RheoCompass's export: one interval, semicolon separated, bracketed units."""
    omega = np.logspace(-1, 2, 7)
    storage, loss = shear(omega)
    rows = [
        "Project:;fixture",
        "Test:;Frequency sweep 150 °C",
        "Result:;Frequency sweep 150 °C 1",
        "Interval and data points:;1;7",
        "Interval data:;Point No.;Angular Frequency;Storage Modulus;Loss Modulus;"
        "Temperature;Status",
        ";;[rad/s];[Pa];[Pa];[°C];[]",
    ]
    for i in range(omega.size):
        rows.append(f";{i + 1};{omega[i]:.6g};{storage[i]:.9g};{loss[i]:.9g};150.00;Dy_auto")
    _write("rheocompass_frequency_sweep.csv", "\n".join(rows) + "\n")


def unit_suffixed():
    """A sweep set with unit-suffixed names (MPa, rad/s, °C), swept high to low, one
    frequency measured twice."""
    rows = ["omega_rad_s,Gp_MPa,Gpp_MPa,T_C"]
    for T in SET_POINTS:
        omega = np.logspace(2, -1, 7)
        omega = np.insert(omega, 3, omega[3] * (1 + 1e-5))  # repeated
        storage, loss = shear(omega, T)
        for i in range(omega.size):
            reading = T + 0.02 * math.sin(i)
            rows.append(f"{omega[i]:.9g},{storage[i] / 1e6:.9g},{loss[i] / 1e6:.9g},{reading:.3f}")
    _write("unit_suffixed_sweeps.csv", "\n".join(rows) + "\n")


def headerless():
    """pyReSpect's G*(ω) layout: ω G′ G″, whitespace separated, # comments."""
    omega = np.logspace(-1, 2, 7)
    storage, loss = shear(omega)
    rows = ["# omega (rad/s)   G' (Pa)   G'' (Pa)"]
    rows += [f"{w:.9e}  {s:.9e}  {x:.9e}" for w, s, x in zip(omega, storage, loss)]
    _write("respect_gst.dat", "\n".join(rows) + "\n")


def complex_and_phase():
    """|G*| and the phase angle δ in degrees, with a units row (kPa, Hz, deg)."""
    f = np.logspace(-2, 1, 7)
    storage, loss = shear(2 * math.pi * f)
    rows = ["Frequency,|G*|,Phase angle", "Hz,kPa,deg"]
    for i in range(f.size):
        rows.append(
            f"{f[i]:.9g},{math.hypot(storage[i], loss[i]) / 1e3:.12g},"
            f"{math.degrees(math.atan2(loss[i], storage[i])):.12g}"
        )
    _write("complex_phase.csv", "\n".join(rows) + "\n")


def eplexor():
    """A Netzsch Gabo EPLEXOR export saved as CSV, as pyvisco reads it: names f, E',
    E'', |E*|, tan delta, T over a units row (Hz, MPa, °C), '---' where the instrument
    has no value, Young's moduli (E = 3G)."""
    rows = ["f,E',E'',|E*|,tan delta,T", "Hz,MPa,MPa,MPa,-,°C"]
    f = np.logspace(-1, 2, 7)
    for T in SET_POINTS:
        storage, loss = shear(2 * math.pi * f, T)
        storage, loss = 3 * storage / 1e6, 3 * loss / 1e6
        for i in range(f.size):
            reading = T - 0.04 + 0.01 * i
            rows.append(
                f"{f[i]:.6g},{storage[i]:.9g},{loss[i]:.9g},"
                f"{math.hypot(storage[i], loss[i]):.9g},{loss[i] / storage[i]:.6g},{reading:.2f}"
            )
    rows.append(f"{f[-1] * 2:.6g},{storage[-1]:.9g},---,---,---,{SET_POINTS[-1]:.2f}")
    _write("eplexor_export.csv", "\n".join(rows) + "\n")


if __name__ == "__main__":
    import jax

    jax.config.update("jax_enable_x64", True)  # the fixtures' digits are float64's
    trios()
    rheocompass()
    unit_suffixed()
    headerless()
    complex_and_phase()
    eplexor()
