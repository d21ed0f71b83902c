"""Matplotlib figures of fits, sweeps, JKR cycles and the paper's figures 3–7.

Every function returns a ``matplotlib.figure.Figure`` (made without pyplot, so no
backend or global state is touched) and, given ``path``, also writes it as PNG
atomically (never over an existing file unless ``force=True``).  This module imports
matplotlib; the core of `jkr_jax` does not.
"""

from __future__ import annotations

import io as _bytes_io

import numpy as np
from matplotlib import cm, colormaps, colors, ticker
from matplotlib.figure import Figure

from . import paper
from .io import write_atomically

COLOURS = {"receding": "tab:red", "growing": "tab:blue"}
CURVE_POINTS = 100  # velocities of a fitted curve (one compiled band evaluation per size)


def save(fig: Figure, path, *, force: bool = False, dpi: int = 120) -> None:
    """Write ``fig`` as PNG to ``path`` atomically."""
    buffer = _bytes_io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    write_atomically(path, buffer.getvalue(), force=force)


_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


class _UnicodeLogFormatter(ticker.LogFormatterSciNotation):
    """matplotlib's log-axis labels (which ticks get one, and their values) written
    as plain text, ``10⁻⁷`` and ``2×10⁻¹``, instead of mathtext: parsing mathtext was
    a third of the time a figure took to draw (1.1 of 3.2 s for the demo's three
    figures, profiled)."""

    def __call__(self, x, pos=None):
        label = super().__call__(x, pos)
        if not label.startswith("$"):
            return label
        text = label.strip("$").removeprefix(r"\mathdefault{").removesuffix("}")
        head, _, exponent = text.replace(r"\times", "×").partition("^{")
        return head + exponent.rstrip("}").translate(_SUPERSCRIPT)


# A log axis spanning at least this many decades gets minor ticks at 2 and 5 only:
# matplotlib's eight per decade were half a figure's drawing time (each tick is two
# lines and two texts), and that dense they are read as shading.
DENSE_DECADES = 3.0


def _light_log_axes(fig):
    for ax in fig.axes:
        for axis, (lo, hi) in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
            if axis.get_scale() != "log":
                continue
            axis.set_major_formatter(_UnicodeLogFormatter())
            axis.set_minor_formatter(_UnicodeLogFormatter(labelOnlyBase=False))
            if lo > 0 and hi > 0 and abs(np.log10(hi / lo)) >= DENSE_DECADES:
                axis.set_minor_locator(ticker.LogLocator(subs=(2.0, 5.0)))


def _finish(fig, path, force):
    _light_log_axes(fig)
    fig.tight_layout()
    if path is not None:
        save(fig, path, force=force)
    return fig


def fit_adhesion(result, V, G, contact, sigma=None, *, curves=None, path=None, force=False):
    """G(V) data with the fitted curve and its 95 % band, per contact.

    ``curves``: ``{"velocity", "G_receding", "G_receding_lower", ...}`` already evaluated
    (as ``jkr-jax fit`` writes them); else they are computed from ``result``.
    """
    fig = Figure(figsize=(6, 4.2))
    ax = fig.add_subplot()
    V, G, contact = np.asarray(V), np.asarray(G), np.asarray(contact)
    if curves is None:
        curves = {"velocity": np.geomspace(V.min() / 3, V.max() * 3, CURVE_POINTS)}
    for kind in ("receding", "growing"):
        sel = contact == kind
        if not sel.any():
            continue
        err = None if sigma is None else np.asarray(sigma)[sel]
        ax.errorbar(
            V[sel], G[sel], yerr=err, fmt="o", ms=4, color=COLOURS[kind], label=f"data, {kind}"
        )
        if f"G_{kind}" not in curves:
            band = result.g_eff(curves["velocity"], kind)
            curves = curves | {
                f"G_{kind}": band.value,
                f"G_{kind}_lower": band.lower,
                f"G_{kind}_upper": band.upper,
            }
        grid = curves["velocity"]
        ax.plot(grid, curves[f"G_{kind}"], color=COLOURS[kind], label=f"fit, {kind}")
        ax.fill_between(
            grid,
            curves[f"G_{kind}_lower"],
            curves[f"G_{kind}_upper"],
            color=COLOURS[kind],
            alpha=0.2,
            lw=0,
        )
    ax.axhline(result.w, color="k", ls=":", lw=1, label=f"w = {result.w:.4g} J/m²")
    ax.set(
        xscale="log",
        yscale="log",
        xlabel="contact-edge velocity V (m/s)",
        ylabel="G (J/m²)",
        title="Effective adhesion: data and fit (95 % band)",
    )
    ax.legend(fontsize=8)
    return _finish(fig, path, force)


def creep_band(t, value, lower, upper, *, truth=None, window=None, path=None, force=False):
    """Recovered normalised creep function ψ(t) with its band (and the probed window)."""
    fig = Figure(figsize=(6, 4.2))
    ax = fig.add_subplot()
    ax.plot(t, value, color="k", label="fitted ψ(t)")
    ax.fill_between(t, lower, upper, color="0.6", alpha=0.4, lw=0, label="95 % band")
    if truth is not None:
        ax.plot(t, truth, "--", color="tab:green", label="truth")
    if window is not None:
        ax.axvspan(*window, color="tab:orange", alpha=0.1, label="dwell times probed")
    ax.set(
        xscale="log", xlabel="t (s)", ylabel="ψ(t) = φ(t)/φ(∞)", title="Recovered creep function"
    )
    ax.legend(fontsize=8)
    return _finish(fig, path, force)


def spectrum(tau, c, c_sd=None, *, path=None, force=False) -> Figure:
    """Retardation spectrum: the weight c_i of each mode against its time τ_i."""
    fig = Figure(figsize=(6, 4.2))
    ax = fig.add_subplot()
    ax.errorbar(tau, c, yerr=c_sd, fmt="o-", ms=3, color="k", ecolor="0.6")
    ax.set(
        xscale="log",
        xlabel="retardation time τ (s)",
        ylabel="weight c",
        title="Retardation spectrum (± 1 sd, marginal)",
    )
    return _finish(fig, path, force)


def sweep(table: dict, *, path=None, force=False, note=None, physical=True) -> Figure:
    """G_eff (J/m² where the table has ``G_*`` columns, else G_eff/w) and the dwell time
    versus V for both contacts (a `jkr-jax sweep` table); ``note`` (the length scale
    and w) goes under the title, ``physical``: V in m/s and t_r in s (else in the
    length's units over the model's time unit)."""
    fig = Figure(figsize=(9, 3.8))
    ax1, ax2 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    joules = "G_receding" in table
    for kind in ("receding", "growing"):
        g = table[f"G_{kind}"] if joules else table[f"g_eff_{kind}"]
        ax1.plot(table["velocity"], g, color=COLOURS[kind], label=kind)
        ax2.plot(table["velocity"], table[f"dwell_time_{kind}"], color=COLOURS[kind], label=kind)
    V = "V (m/s)" if physical else "V (ε/T)"
    ax1.set(xscale="log", yscale="log", xlabel=V, title="Effective adhesion",
            ylabel="G_eff (J/m²)" if joules else "G_eff / w")  # fmt: skip
    ax2.set(xscale="log", yscale="log", xlabel=V, title="Dwell time",
            ylabel="t_r (s)" if physical else "t_r (T)")  # fmt: skip
    ax1.legend(fontsize=8)
    if note:
        fig.suptitle(note, fontsize=9)
    return _finish(fig, path, force)


THEORY_STYLES = {
    "double_hertz": ("double-Hertz zone (the paper)", "k", "-"),
    "dugdale": ("Dugdale zone", "tab:orange", "-"),
    "persson_brener": ("Persson-Brener", "tab:green", "-"),
    "creep_p1_3": ("creep-function approx., p = 1/3", "tab:grey", "--"),
    "creep_p1_4": ("creep-function approx., p = 1/4", "tab:grey", ":"),
}


def theories(table: dict, *, path=None, force=False, note=None, physical=True) -> Figure:
    """G_eff versus V under each crack-tip theory (a `jkr-jax compare` table): in J/m²
    where the table has ``G_*`` columns (``--w``), else G_eff/w; ``note`` and
    ``physical`` as `sweep`."""
    fig = Figure(figsize=(9, 3.8))
    joules = any(name.startswith("G_") for name in table)
    for i, contact in enumerate(("receding", "growing")):
        ax = fig.add_subplot(1, 2, i + 1)
        for name, (label, colour, style) in THEORY_STYLES.items():
            column = f"G_{contact}_{name}" if joules else f"{contact}_{name}"
            if column in table:
                ax.plot(table["velocity"], table[column], style, color=colour, label=label)
        ax.set(xscale="log", yscale="log", xlabel="V (m/s)" if physical else "V (ε/T)",
               ylabel="G_eff (J/m²)" if joules else "G_eff / w", title=contact)  # fmt: skip
        ax.grid(True, which="both", alpha=0.3)
        if i == 0:
            ax.legend(fontsize=7)
    if note:
        fig.suptitle(note, fontsize=9)
    return _finish(fig, path, force)


def cycle(result, *, path=None, force=False) -> Figure:
    """A JKR cycle: force against penetration (hysteresis loop) and radius against time."""
    fig = Figure(figsize=(9, 3.8))
    ax1, ax2 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    ax1.plot(1e6 * result.penetration, 1e3 * result.force, color="k")
    ax1.set(
        xlabel="penetration δ (µm)",
        ylabel="force F (mN)",
        title=(
            f"Hysteresis; no separation, force minimum {1e3 * result.pull_off_force:.3g} mN"
            if result.separation_force is None
            else f"Hysteresis; pull-off {1e3 * result.pull_off_force:.3g} mN"
        ),
    )
    ax2.plot(result.time, 1e6 * result.radius, color="k")
    for t, kind, *_ in result.events:
        ax2.axvline(t, color="tab:red", ls=":", lw=1)
        ax2.annotate(kind, (t, 0), rotation=90, fontsize=7, va="bottom")
    ax2.set(xlabel="time (s)", ylabel="contact radius a (µm)", title="Contact radius")
    return _finish(fig, path, force)


def cycle_fit(fit, cycles, *, names=None, path=None, force=False) -> Figure:
    """Each measured cycle (`CycleData`: force and radius against time, dots) with the
    cycle `fit_cycles` fitted over it (lines): one row per cycle."""
    n = len(cycles)
    fig = Figure(figsize=(9, 3.0 * n))
    for i, (data, result) in enumerate(zip(cycles, fit.cycles)):
        name = names[i] if names is not None else f"cycle {i + 1}"
        for j, (column, scale, label) in enumerate(
            (("force", 1e3, "force F (mN)"), ("radius", 1e6, "contact radius a (µm)"))
        ):
            ax = fig.add_subplot(n, 2, 2 * i + j + 1)
            measured = getattr(data, column)
            if measured is not None:
                ax.plot(data.time, scale * measured, ".", ms=2, color="0.55", label="measured")
            ax.plot(result.time, scale * getattr(result, column), color="k", lw=1, label="fitted")
            ax.set(xlabel="time (s)", ylabel=label, title=f"{name}: {column}")
            if i == 0 and j == 0:
                ax.legend(frameon=False, fontsize=8)
    fig.suptitle(
        f"fit_cycles: w = {fit.w:.4g} J/m², k = {fit.k:.3g}, reduced χ² = {fit.reduced_chi2:.3g}"
    )
    return _finish(fig, path, force)


def paper_figure(number: int, data: dict, *, path=None, force=False) -> Figure:
    """One of the paper's figures 3–7 from `jkr_jax.paper.figure_data`."""
    fig = Figure(figsize=(5.5, 4.2))
    ax = fig.add_subplot()
    if number == 7:
        t = data["t"]
        ax.plot(t, data["phi1_opening"], color=COLOURS["receding"], label="φ1,op (opening)")
        ax.plot(t, data["phi1_closing"], color=COLOURS["growing"], label="φ1,cl (closing)")
        ax.plot(
            t,
            data["creep_t_over_3"],
            "--",
            color=COLOURS["receding"],
            label="creep function φ(t/3)",
        )
        ax.plot(
            t,
            data["creep_2t_over_3"],
            "--",
            color=COLOURS["growing"],
            label="creep function φ(2t/3)",
        )
        ax.plot(t, data["phi0"], color="k", label="φ0 (coupling)")
        ax.plot(t, data["phi0_short_time"], ":", color="k", label="φ0 short time, φ(t/2)")
        ax.set(xscale="log", yscale="log", xlabel="t / T", ylabel="E∞* φ / 2")
    else:
        V = data["V"]
        names = {
            3: [("eps_opening", "opening crack"), ("eps_closing", "closing crack")],
            4: [("t_r_opening", "opening crack"), ("t_r_closing", "closing crack")],
            5: [("C_receding", "receding"), ("C_growing", "growing")],
            6: [("G_receding", "receding"), ("G_growing", "growing")],
        }[number]
        for (name, label), kind in zip(names, ("receding", "growing")):
            ax.plot(V, data[name], color=COLOURS[kind], label=label)
        if number == 6:
            for kind in ("receding", "growing"):
                ax.plot(
                    V,
                    data[f"product_rule_{kind}"],
                    "--",
                    color=COLOURS[kind],
                    label=f"product rule, {kind}",
                )
        ylabel = {3: "ε / ε0", 4: "t_r / T", 5: "C E∞* / 2", 6: "G_eff / w"}[number]
        ax.set(xscale="log", yscale="log", xlabel="V T / ε0", ylabel=ylabel)
    ax.set_title(f"Fig. {number}: {paper.TITLES[number]}", fontsize=9)
    ax.legend(fontsize=7)
    return _finish(fig, path, force)


def rheology(result, omega, storage, loss, *, path=None, force=False) -> Figure:
    """A DMA fit: storage and loss moduli and tan δ (data and fit with its 95 % band),
    and the recovered creep function ψ(t)."""
    fig = Figure(figsize=(10, 7.5))
    ax1, ax2 = fig.add_subplot(2, 2, 1), fig.add_subplot(2, 2, 2)
    ax3 = fig.add_subplot(2, 2, 3)
    lo, hi = result.frequency_window
    grid = np.geomspace(lo / 10.0, hi * 10.0, CURVE_POINTS)
    name = result.modulus
    for values, band, colour, label in (
        (storage, result.storage_modulus(grid), "tab:blue", f"{name}′"),
        (loss, result.loss_modulus(grid), "tab:red", f"{name}″"),
    ):
        ax1.plot(omega, values, "o", ms=3, color=colour, label=f"data {label}")
        ax1.plot(grid, band.value, color=colour, label=f"fit {label}")
        ax1.fill_between(grid, band.lower, band.upper, color=colour, alpha=0.2, lw=0)
    ax1.set(xscale="log", yscale="log", xlabel="ω (rad/s)", ylabel=f"{name} (Pa)",
            title="Storage and loss moduli (95 % band)")  # fmt: skip
    ax1.legend(fontsize=8)
    tan = result.loss_modulus(grid).value / result.storage_modulus(grid).value
    ax2.plot(omega, np.asarray(loss) / np.asarray(storage), "o", ms=3, color="k", label="data")
    ax2.plot(grid, tan, color="k", label="fit")
    ax2.set(xscale="log", yscale="log", xlabel="ω (rad/s)", ylabel="tan δ", title="Loss tangent")
    ax2.legend(fontsize=8)
    t = np.geomspace(0.01 / hi, 100.0 / lo, CURVE_POINTS)
    band = result.creep(t)
    ax3.plot(t, band.value, color="k", label="ψ(t)")
    ax3.fill_between(t, band.lower, band.upper, color="0.6", alpha=0.4, lw=0, label="95 % band")
    ax3.axvspan(1.0 / hi, 1.0 / lo, color="tab:orange", alpha=0.1, label="1/ω of the data")
    ax3.set(xscale="log", xlabel="t (s)", ylabel="ψ(t) = φ(t)/φ(∞)", title="Creep function")
    ax3.legend(fontsize=8)
    ax4 = fig.add_subplot(2, 2, 4)
    relax = result.relaxation
    ax4.plot(relax.rho, relax.E, "o-", ms=3, color="k")
    ax4.set_ylim(bottom=1e-6 * float(np.max(relax.E)))  # weaker modes are the prior's tail
    ax4.set(xscale="log", yscale="log", xlabel="relaxation time ρ (s)", ylabel=f"{name}_i (Pa)",
            title=f"Relaxation spectrum ({name}∞ = {result.E_inf:.3g} Pa)")  # fmt: skip
    return _finish(fig, path, force)


def master_curve(curve, *, path=None, force=False) -> Figure:
    """Time–temperature superposition: the shifted sweeps (master curve at T_ref) and
    log a_T against temperature with its ± 2 sd bars and the fitted law."""
    fig = Figure(figsize=(10, 4))
    ax1, ax2 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    temps = curve.temperatures
    # one colour per temperature on a sequential map with a colour bar: ten cycled
    # colours made sweeps of 18 temperatures share them
    cmap = colormaps["viridis"]
    norm = colors.Normalize(float(temps.min()), float(temps.max()))
    for T in temps:
        sel, colour = curve.temperature == T, cmap(norm(T))
        ax1.plot(curve.omega_reduced[sel], curve.storage[sel], "o", ms=3, color=colour)
        ax1.plot(curve.omega_reduced[sel], curve.loss[sel], "^", ms=3, color=colour)
    bar = fig.colorbar(cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax1, pad=0.02)
    bar.set_label("T (°C)")
    grid = np.geomspace(curve.omega_reduced.min(), curve.omega_reduced.max(), CURVE_POINTS)
    ax1.plot(grid, curve.rheology.storage_modulus(grid).value, color="k", lw=1, label="fit ′")
    ax1.plot(grid, curve.rheology.loss_modulus(grid).value, color="k", ls="--", lw=1,
             label="fit ″")  # fmt: skip
    title = f"Master curve at {curve.T_ref:g} °C (o ′, ^ ″)"
    ax1.set(xscale="log", yscale="log", xlabel="reduced frequency ω a_T (rad/s)",
            ylabel="modulus (Pa)", title=title)  # fmt: skip
    ax1.legend(fontsize=7, ncol=2)
    ax2.errorbar(temps, curve.log_aT, yerr=2 * curve.log_aT_sd, fmt="o", ms=3, color="k",
                 ecolor="tab:blue", elinewidth=2, capsize=3, label="shift factors")  # fmt: skip
    if curve.shift != "free":
        T = np.linspace(temps.min(), temps.max(), CURVE_POINTS)
        ax2.plot(T, curve.log_shift(T), color="tab:red", label=curve.shift.upper())
    ax2.set(xlabel="T (°C)", ylabel="log10 a_T", title="Shift factors (± 2 sd)")
    ax2.legend(fontsize=8)
    return _finish(fig, path, force)
