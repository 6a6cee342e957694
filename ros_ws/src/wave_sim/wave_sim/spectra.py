"""Wave spectra S(ω) of long-crested irregular seas, one-sided, in m²·s/rad over ω in rad/s.

Every spectrum here is ``A/ω⁵ · exp(−B/ω⁴)`` (Pierson-Moskowitz shape), JONSWAP adding a peak
enhancement. For that shape the moments have closed forms (Γ the gamma function):

    m_n = ∫₀^∞ ωⁿ S dω = (A/4) · B^((n−4)/4) · Γ((4−n)/4)     (n < 4)
    m0 = A/(4B),   ωp = (4B/5)^(1/4),   cumulative energy F(ω) = exp(−B/ω⁴)

which the tests use as the independent reference. Hs = 4√m0 throughout (spectral significant
wave height H_m0, equal to H1/3 of a narrow-band Gaussian sea).

The paper's Eq. 26 is the ITTC single-parameter spectrum (Hs = H1/3 in m), implemented in the
form of the ITTC recommendation::

    S(ω) = 0.78/ω⁵ · exp(−3.11/(Hs² ω⁴))

It is the Pierson-Moskowitz spectrum with Phillips' constant α = 8.1e-3, A = αg² = 0.779 ≈ 0.78
and B = 4αg²/Hs² = 3.116/Hs² (g = 9.80665; 3.118 with g = 9.81). The paper prints 3.12 in place
of 3.11. Neither constant is exact: m0 = A/(4B) equals Hs²/16 exactly only for B·Hs² = 4A, which
with A = 0.78 is 3.12 (the paper's value); with 3.11 m0 is 16·0.78/(4·3.11) = 1.0032 × Hs²/16
(0.32 % high, 4√m0 = 1.0016·Hs) and Tp is 0.08 % longer. ITTC1_B keeps the ITTC's 3.11
(docs/sea_and_ship.md §1 says why); the tests pin both relations. Because B depends on Hs only,
the peak period follows from Hs: Tp = 2π (Hs²/(0.8·3.11))^(1/4) ≈ 5.00 √Hs s
(:func:`ittc_single_tp`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike
from scipy.integrate import trapezoid

G = 9.80665  #: standard gravity [m/s²]

ITTC1_A = 0.78  #: Eq. 26 numerator αg² [m²/s⁴]
ITTC1_B = 3.11  #: Eq. 26 exponent constant, ITTC form (the paper prints 3.12) [m²/s⁴]; B = 3.11/Hs²
ITTC2_A = 173.0  #: ITTC two-parameter: A = 173 Hs²/T1⁴ [m²/s⁴ with Hs in m, T1 in s]
ITTC2_B = 691.0  #: ITTC two-parameter: B = 691/T1⁴ [1/s⁴]


def _pm_shape(omega: ArrayLike, a: float, b: float) -> np.ndarray:
    """A/ω⁵·exp(−B/ω⁴) for ω > 0, 0 for ω ≤ 0 (and for A = 0), same shape as ``omega``."""
    w = np.asarray(omega, dtype=float)
    out = np.zeros_like(w)
    pos = w > 0.0
    if a == 0.0 or not np.any(pos):
        return out
    wp = w[pos]
    out[pos] = a / wp**5 * np.exp(-b / wp**4)
    return out


def ittc_single(omega: ArrayLike, hs_m: float) -> np.ndarray:
    """Eq. 26, ITTC single-parameter spectrum S(ω) = 0.78/ω⁵·exp(−3.11/(Hs²ω⁴)) (module doc: 3.11).

    Args:
        omega: wave frequencies ω [rad/s], any shape.
        hs_m: significant wave height Hs [m] (0 gives a calm sea, S ≡ 0).

    Returns:
        S(ω) [m²·s/rad], shape of ``omega``.
    """
    if hs_m <= 0.0:
        return np.zeros_like(np.asarray(omega, dtype=float))
    return _pm_shape(omega, ITTC1_A, ITTC1_B / hs_m**2)


def ittc_single_tp(hs_m: float) -> float:
    """Peak period [s] of :func:`ittc_single`: ωp⁴ = 4B/5 with B = 3.11/Hs², Tp = 2π/ωp ≈ 5.00√Hs."""
    if hs_m <= 0.0:
        msg = f'hs_m must be > 0 for a peak period, got {hs_m!r}'
        raise ValueError(msg)
    return 2.0 * math.pi / (0.8 * ITTC1_B / hs_m**2) ** 0.25


def ittc_two(omega: ArrayLike, hs_m: float, t1_s: float) -> np.ndarray:
    """ITTC two-parameter spectrum S(ω) = A/ω⁵·exp(−B/ω⁴), A = 173 Hs²/T1⁴, B = 691/T1⁴.

    Args:
        omega: ω [rad/s], any shape.
        hs_m: significant wave height [m].
        t1_s: mean (centroid) period T1 = 2π m0/m1 [s]; peak period Tp = 1.296·T1.

    Returns:
        S(ω) [m²·s/rad], shape of ``omega``.
    """
    if t1_s <= 0.0:
        msg = f't1_s must be > 0, got {t1_s!r}'
        raise ValueError(msg)
    return _pm_shape(omega, ITTC2_A * hs_m**2 / t1_s**4, ITTC2_B / t1_s**4)


def ittc_two_t1(tp_s: float) -> float:
    """T1 [s] of the ITTC two-parameter spectrum with peak period ``tp_s``: ωp = (4·691/5)^(1/4)/T1."""
    return tp_s * (0.8 * ITTC2_B) ** 0.25 / (2.0 * math.pi)


def pierson_moskowitz(omega: ArrayLike, hs_m: float, tp_s: float) -> np.ndarray:
    """Pierson-Moskowitz spectrum in DNV-RP-C205 form (m0 = Hs²/16 exactly).

        S(ω) = (5/16) Hs² ωp⁴ ω⁻⁵ exp(−(5/4)(ωp/ω)⁴),   ωp = 2π/Tp

    Args:
        omega: ω [rad/s], any shape.
        hs_m: significant wave height [m].
        tp_s: peak period [s].

    Returns:
        S(ω) [m²·s/rad], shape of ``omega``.
    """
    if tp_s <= 0.0:
        msg = f'tp_s must be > 0, got {tp_s!r}'
        raise ValueError(msg)
    wp = 2.0 * math.pi / tp_s
    return _pm_shape(omega, 5.0 / 16.0 * hs_m**2 * wp**4, 1.25 * wp**4)


def jonswap(
    omega: ArrayLike,
    hs_m: float,
    tp_s: float,
    gamma: float = 3.3,
    sigma_a: float = 0.07,
    sigma_b: float = 0.09,
) -> np.ndarray:
    """JONSWAP spectrum with the DNV-RP-C205 normalisation A_γ = 1 − 0.287 ln γ.

        S(ω) = A_γ · S_PM(ω) · γ^exp(−(ω−ωp)²/(2σ²ωp²)),  σ = σa (ω ≤ ωp), σb (ω > ωp)

    A_γ keeps 4√m0 ≈ Hs (DNV states it for 1 ≤ γ ≤ 7; γ = 1 is Pierson-Moskowitz).

    Args:
        omega: ω [rad/s], any shape.
        hs_m: significant wave height [m].
        tp_s: peak period [s].
        gamma: peak enhancement factor γ [-].
        sigma_a, sigma_b: spectral width parameters below/above the peak [-].

    Returns:
        S(ω) [m²·s/rad], shape of ``omega``.
    """
    if gamma < 1.0:
        msg = f'gamma must be >= 1, got {gamma!r}'
        raise ValueError(msg)
    w = np.asarray(omega, dtype=float)
    wp = 2.0 * math.pi / tp_s
    sigma = np.where(w <= wp, sigma_a, sigma_b)
    peak = gamma ** np.exp(-0.5 * ((w - wp) / (sigma * wp)) ** 2)
    return jonswap_normalisation(gamma) * pierson_moskowitz(w, hs_m, tp_s) * peak


def jonswap_normalisation(gamma: float) -> float:
    """A_γ = 1 − 0.287 ln γ (DNV-RP-C205 Eq. 3.5.5.3)."""
    return 1.0 - 0.287 * math.log(gamma)


def spectral_moment(omega: ArrayLike, s: ArrayLike, n: int) -> float:
    """m_n = ∫ ωⁿ S(ω) dω by the trapezoidal rule on the given (increasing) grid.

    Args:
        omega: ω grid [rad/s], shape (m,), increasing.
        s: S(ω) on that grid [m²·s/rad], shape (m,).
        n: moment order.

    Returns:
        m_n [m²·(rad/s)ⁿ].
    """
    w = np.asarray(omega, dtype=float)
    return float(trapezoid(w**n * np.asarray(s, dtype=float), w))


def hs_from_spectrum(omega: ArrayLike, s: ArrayLike) -> float:
    """Spectral significant wave height H_m0 = 4√m0 [m]."""
    return 4.0 * math.sqrt(max(spectral_moment(omega, s, 0), 0.0))


SPECTRA = ('ittc_single', 'ittc_two', 'pierson_moskowitz', 'jonswap')


def spectrum(
    name: str,
    omega: ArrayLike,
    hs_m: float,
    tp_s: float,
    gamma: float = 3.3,
    sigma_a: float = 0.07,
    sigma_b: float = 0.09,
) -> np.ndarray:
    """Evaluate spectrum ``name`` (one of :data:`SPECTRA`) with Hs [m] and peak period Tp [s].

    ``tp_s`` is always the peak period: ittc_single ignores it (its Tp follows from Hs), ittc_two
    converts it to T1 with :func:`ittc_two_t1`.
    """
    if name == 'ittc_single':
        return ittc_single(omega, hs_m)
    if name == 'ittc_two':
        return ittc_two(omega, hs_m, ittc_two_t1(tp_s))
    if name == 'pierson_moskowitz':
        return pierson_moskowitz(omega, hs_m, tp_s)
    if name == 'jonswap':
        return jonswap(omega, hs_m, tp_s, gamma, sigma_a, sigma_b)
    msg = f'unknown spectrum {name!r}; allowed {", ".join(SPECTRA)}'
    raise ValueError(msg)
