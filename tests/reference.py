"""High-precision references computed with mpmath (independent of the library)."""

import mpmath as mp

KINDS = ("creep", "coupling", "opening", "closing")


def _dps_for(x):
    # cancellation in 1 - K(x) loses ~3 |log10 x| digits at small x
    small = max(0.0, -float(mp.log10(x))) if x > 0 else 0.0
    return max(mp.mp.dps, int(40 + 3 * small))


def complement(kind, x):
    """1 - K(x) for one exponential mode (mpmath, exact closed forms)."""
    x = mp.mpf(x)
    with mp.workdps(_dps_for(x)):
        e = mp.exp(-x)
        if kind == "creep":
            return 1 - e
        if kind == "coupling":
            return 1 - (1 - e) / x
        if kind == "opening":
            return 1 - 2 * (x - 1 + e) / x**2
        if kind == "closing":
            return 1 - 2 * (1 - (1 + x) * e) / x**2
    raise ValueError(kind)


def prony_functional(kind, k, c, tau, t):
    """Normalised functional ψ_F(t) = k + Σ c_i (1 - K_F(t/τ_i)) of a Prony series."""
    return mp.mpf(k) + mp.fsum(
        mp.mpf(ci) * complement(kind, mp.mpf(t) / mp.mpf(ti)) for ci, ti in zip(c, tau)
    )


_WEIGHT = {
    "coupling": lambda u: 1,
    "opening": lambda u: 2 * (1 - u),
    "closing": lambda u: 2 * u,
}


def quadrature_functional(kind, psi, t, decades=40):
    """∫_0^1 w(u) ψ(t u) du by mpmath quadrature split at every decade of u."""
    t = mp.mpf(t)
    if kind == "creep":
        return psi(t)
    points = [mp.mpf(0)] + [mp.mpf(10) ** (-j) for j in range(decades, -1, -1)]
    w = _WEIGHT[kind]
    return mp.quad(lambda u: w(u) * psi(t * u), points)


def power_law_psi(k, T, n):
    k, T, n = mp.mpf(k), mp.mpf(T), mp.mpf(n)
    return lambda t: 1 - (1 - k) / (1 + (t / T) ** n)


def power_law_functional(kind, k, T, n, t):
    """ψ_F(t) of `power_law_psi` in closed form (Gauss's hypergeometric function).

    With ``a = (t/T)^n``, ``∫_0^1 u^(m−1) du / (1 + a u^n) = 2F1(1, m/n; 1 + m/n; −a)/m``
    (termwise from the geometric series, continued analytically to every a > 0), so the
    weights 1, 2(1 − u) and 2u of `quadrature_functional` need m = 1 and m = 2 only.
    Exact to the working precision and ~100 times cheaper than the quadrature, which
    checks it (``tests/test_functionals.py``).
    """
    k, T, n = mp.mpf(k), mp.mpf(T), mp.mpf(n)
    if kind == "creep":
        return power_law_psi(k, T, n)(t)
    a = (mp.mpf(t) / T) ** n
    first = mp.hyp2f1(1, 1 / n, 1 + 1 / n, -a)  # m = 1: ∫ du / (1 + a u^n)
    second = mp.hyp2f1(1, 2 / n, 1 + 2 / n, -a) / 2  # m = 2: ∫ u du / (1 + a u^n)
    if kind == "coupling":
        return 1 - (1 - k) * first
    if kind == "opening":
        return 1 - 2 * (1 - k) * (first - second)
    if kind == "closing":
        return 1 - 2 * (1 - k) * second
    raise ValueError(kind)


def dwell_time(psi1, eps_inf, V, k):
    """Root of t ψ1(t) = eps_inf / V, bracketed in [L, L/k] (mpmath, dps 40)."""
    with mp.workdps(40):
        L = mp.mpf(eps_inf) / mp.mpf(V)
        lo, hi = mp.log(L), mp.log(L / mp.mpf(k))

        def f(s):
            t = mp.exp(s)
            return s + mp.log(psi1(t)) - mp.log(L)

        if f(hi) <= 0:
            return L / mp.mpf(k)
        s = mp.findroot(f, (lo, hi), solver="anderson", tol=mp.mpf(10) ** -35)
        return mp.exp(s)
