"""Design-level acceptance of the H-infinity filter (issue 4): Riccati, gamma_min, Kalman limit.

Tolerances: the Riccati residual bound 1e-9 (relative) is the issue's; symmetry/PSD at 1e-12 of
||X|| (round-off of an n <= 10 Schur solution is ~1e-15); the Kalman comparison at 1e-6 relative
because gamma = 1e8 leaves a gamma^-2 = 1e-16 perturbation and the independent solvers agree to
~1e-12; closed forms to 1e-12.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg as sla

from hinf_filter.design import HinfConfig as _HinfConfig
from hinf_filter.design import (
    HinfError,
    HinfNotSolvable,
    design,
    filter_delay_s,
    hinf_solvable,
    min_gamma,
    plant_ss,
    riccati_residual,
    solve_hinf_riccati,
    ss_response,
    wave_model_ss,
)
from wavecomp_common.config import ConfigError, from_mapping


def HinfConfig(**kw: object) -> _HinfConfig:  # noqa: N802 - stands in for the class
    """These tests are about the paper-form band-pass (form='weighted', fixed omega0) unless told otherwise;
    the default 'lines' form has its own module (test_lines.py)."""
    kw.setdefault('form', 'weighted')
    kw.setdefault('adaptive_omega0', False)
    return _HinfConfig(**kw)


#: the default sea of wave_sim (Beaufort 4, vessel mode) has its deck-heave peak here [Hz]
F0_VESSEL_HZ = 0.2532
CONFIGS = {
    'default': HinfConfig(),
    'vessel_f0': HinfConfig(omega0_rad_s=2 * math.pi * F0_VESSEL_HZ),
    'paper': HinfConfig(form='paper'),
    'zoh': HinfConfig(discretisation='zoh'),
}


@pytest.mark.parametrize('name', sorted(CONFIGS))
def test_riccati_solution_invariants(name: str) -> None:
    d = design(CONFIGS[name])
    p = d.plant
    x = np.array(d.X)
    assert d.riccati_residual <= 1e-9
    assert riccati_residual(p.A, p.B1, p.C1, p.C2n, d.gamma, x) <= 1e-9
    assert np.linalg.norm(x - x.T) <= 1e-12 * np.linalg.norm(x)
    assert np.min(np.linalg.eigvalsh(x)) >= -1e-12 * np.linalg.norm(x)
    af = p.A - x @ p.C2n.T @ p.C2n
    np.testing.assert_allclose(d.continuous.A, af, rtol=0, atol=1e-12 * np.abs(af).max())
    np.testing.assert_allclose(d.continuous.B, x @ p.C2n.T / p.sigma_v, rtol=1e-12)
    np.testing.assert_array_equal(d.continuous.C, p.C1)  # Cf = C1, Df = 0 (Eq. 9)
    assert d.continuous.D[0, 0] == 0.0
    assert np.max(np.linalg.eigvals(af).real) < 0.0  # Af Hurwitz
    assert np.max(np.abs(np.linalg.eigvals(d.discrete.A))) < 1.0  # inside the unit circle
    assert d.gamma == pytest.approx((1 + d.cfg.gamma_margin) * d.gamma_min, rel=1e-12)


@pytest.mark.parametrize('name', ['default', 'vessel_f0', 'paper'])
def test_gamma_min_is_minimal_within_one_percent(name: str) -> None:
    d = design(CONFIGS[name])
    p = d.plant
    assert hinf_solvable(p.A, p.B1, p.C1, p.C2n, d.gamma_min)
    with pytest.raises(HinfNotSolvable) as exc:
        solve_hinf_riccati(p.A, p.B1, p.C1, p.C2n, 0.99 * d.gamma_min)
    assert exc.value.reason


def test_gamma_to_infinity_gives_the_kalman_filter() -> None:
    """Bf(gamma) -> Kalman gain from solve_continuous_are and from control.lqe (independent)."""
    control = pytest.importorskip('control')
    cfg = CONFIGS['default']
    p = plant_ss(cfg)
    c2 = p.C2n * p.sigma_v  # raw measurement matrix
    rn = np.array([[p.sigma_v**2]])
    qn = np.eye(p.B1.shape[1])
    pc = sla.solve_continuous_are(p.A.T, c2.T, p.B1 @ qn @ p.B1.T, rn)
    l_care = pc @ c2.T / p.sigma_v**2
    l_lqe, p_lqe, _ = control.lqe(p.A, p.B1, c2, qn, rn)
    np.testing.assert_allclose(
        l_care, np.asarray(l_lqe), rtol=1e-6, atol=1e-9 * np.abs(l_care).max()
    )
    errs = []
    for gamma in (1.0, 10.0, 1e3, 1e8):
        x = solve_hinf_riccati(p.A, p.B1, p.C1, p.C2n, gamma)
        bf = x @ p.C2n.T / p.sigma_v
        errs.append(np.linalg.norm(bf - l_care) / np.linalg.norm(l_care))
    assert errs[-1] <= 1e-6
    assert all(b <= a * 1.0001 for a, b in zip(errs, errs[1:]))  # converges monotonically
    x_inf = solve_hinf_riccati(p.A, p.B1, p.C1, p.C2n, math.inf)
    np.testing.assert_allclose(x_inf, np.asarray(p_lqe), rtol=1e-6, atol=1e-9 * np.abs(x_inf).max())


def test_scalar_riccati_closed_form() -> None:
    """n = 1: 2 a X - r X^2 + b^2 = 0, r = c2^2 - c1^2/g^2 -> X = (a + sqrt(a^2 + r b^2)) / r."""
    a, b, c1, c2 = -0.3, 0.7, 1.0, 2.0
    for g in (0.6, 1.0, 5.0):
        r = c2**2 - c1**2 / g**2
        x = solve_hinf_riccati(
            np.array([[a]]), np.array([[b]]), np.array([[c1]]), np.array([[c2]]), g
        )
        assert x[0, 0] == pytest.approx((a + math.sqrt(a * a + r * b * b)) / r, rel=1e-12)
    # gamma_min: the Hamiltonian eigenvalues +-sqrt(a^2 + r b^2) reach 0 at
    # r = -a^2/b^2, i.e. gamma_min = c1 / sqrt(c2^2 + a^2/b^2)
    gmin = c1 / math.sqrt(c2**2 + a**2 / b**2)
    m = [np.array([[v]]) for v in (a, b, c1, c2)]
    assert min_gamma(*m) == pytest.approx(gmin, rel=2e-4)
    assert hinf_solvable(*m, 1.001 * gmin) and not hinf_solvable(*m, 0.999 * gmin)


def test_wave_model_is_eq6() -> None:
    cfg = HinfConfig(xi=0.1, omega0_rad_s=1.3, sigma_w=0.8)
    s = 1j * np.array([0.2, 1.3, 4.0])
    h = ss_response(wave_model_ss(cfg), s)
    k = 2 * 0.1 * 1.3 * 0.8
    np.testing.assert_allclose(h, k * s / (s**2 + 2 * 0.1 * 1.3 * s + 1.3**2), rtol=1e-12)
    assert abs(h[1]) == pytest.approx(0.8, rel=1e-12)  # |h(j w0)| = sigma_w


def test_design_depends_only_on_noise_ratios() -> None:
    """Scaling sigma_w, sigma_v, k_v, sigma_b together leaves the filter unchanged (one design
    serves heave in m and roll/pitch in rad). Tolerance 1e-4: gamma_min is bisected to 1e-4."""
    base = CONFIGS['default']
    k = 0.01
    scaled = dataclasses.replace(
        base,
        sigma_w=base.sigma_w * k,
        sigma_v=base.sigma_v * k,
        interference_gain=base.interference_gain * k,
        bias_sigma=base.bias_sigma * k,
    )
    f = np.array([0.05, base.f0_hz, 0.5, 3.3])
    np.testing.assert_allclose(
        design(scaled).response(f), design(base).response(f), rtol=1e-4, atol=1e-8
    )
    assert design(scaled).gamma_min / k == pytest.approx(design(base).gamma_min, rel=2e-4)


def test_paper_form_cannot_reach_the_spec() -> None:
    """The reason for the weighting: Eq. 4-9 alone gives a relative-degree-1 (|F| ~ 1/f) filter.
    At the vessel's f0 no (xi, sigma_v, margin) meets +-1 dB at f0 and <= 0.05 above 0.5 Hz; at
    1/5.5 Hz only a sinusoid tracker (xi ~ 0.005: group delay ~15 s) does."""
    for xi in (0.005, 0.02, 0.1, 0.26):
        for sv in np.geomspace(0.01, 10.0, 7):
            for margin in (0.5, 1e3):
                d = design(
                    HinfConfig(
                        form='paper',
                        xi=xi,
                        sigma_v=float(sv),
                        gamma_margin=margin,
                        omega0_rad_s=2 * math.pi * F0_VESSEL_HZ,
                    )
                )
                gain_f0_db = 20 * math.log10(d.gain_f0)
                stop = float(np.max(np.abs(d.response(np.linspace(0.5, 24.9, 300)))))
                assert not (abs(gain_f0_db) <= 1.0 and stop <= 0.05), (xi, sv, gain_f0_db, stop)
                assert d.order == 2
    tracker = design(HinfConfig(form='paper', xi=0.005, sigma_v=0.084, gamma_margin=1e3))
    assert tracker.group_delay_s > 10.0


def test_matrix_response_meets_the_spec_and_delay_is_phase_delay() -> None:
    for name in ('default', 'vessel_f0'):
        d = design(CONFIGS[name])
        f = np.linspace(0.5, 24.99, 4000)
        assert float(np.max(np.abs(d.response(f)))) <= 0.05
        assert abs(20 * math.log10(d.gain_f0)) <= 1.0
        assert abs(d.phase_lag_deg_f0) <= 10.0
        assert filter_delay_s(d.cfg) == max(0.0, d.phase_delay_s)
        assert d.phase_delay_s == pytest.approx(
            math.radians(d.phase_lag_deg_f0) / d.cfg.omega0_rad_s
        )
        # analytic group delay against a finite difference of the phase
        f0, df = d.cfg.f0_hz, 1e-5
        ph = np.unwrap(np.angle(d.response([f0 - df, f0 + df])))
        assert d.group_delay_s == pytest.approx(-(ph[1] - ph[0]) / (2 * math.pi * 2 * df), rel=1e-4)
        assert abs(d.response(1e-9)[0]) <= 1e-6  # bias model: DC blocked exactly


def test_tustin_is_prewarped_at_f0() -> None:
    """F_d(z) = F_c(alpha (z - 1)/(z + 1)), alpha = w0 / tan(w0 T / 2): exact at f0."""
    d = design(CONFIGS['default'])
    cfg = d.cfg
    np.testing.assert_allclose(d.response(cfg.f0_hz), d.continuous_response(cfg.f0_hz), rtol=1e-9)
    alpha = cfg.omega0_rad_s / math.tan(0.5 * cfg.omega0_rad_s * cfg.sample_dt_s)
    f = np.array([0.05, 0.5, 3.3, 20.0])
    z = np.exp(2j * math.pi * f * cfg.sample_dt_s)
    np.testing.assert_allclose(
        d.response(f), ss_response(d.continuous, alpha * (z - 1) / (z + 1)), rtol=1e-8, atol=1e-12
    )


@pytest.mark.parametrize(
    'field, value',
    [
        ('xi', 0.0),
        ('omega0_rad_s', -1.0),
        ('sigma_v', 0.0),
        ('gamma_margin', 0.0),
        ('interference_order', 0),
        ('form', 'kalman'),
        ('discretisation', 'euler'),
        ('sample_dt_s', 2.0),
        ('adapt_window_s', 1.0),
        ('sigma_w', float('nan')),
    ],
)
def test_config_errors_name_the_field(field: str, value: object) -> None:
    with pytest.raises(ConfigError, match=field):
        HinfConfig(**{field: value})


def test_cross_field_errors_are_hinf_errors_naming_the_field() -> None:
    with pytest.raises(HinfError, match='omega0_rad_s'):
        HinfConfig(omega0_rad_s=5.0, sample_dt_s=0.5)
    with pytest.raises(HinfError, match='adapt_omega_min_rad_s'):
        HinfConfig(adapt_omega_min_rad_s=2.0, adapt_omega_max_rad_s=1.0)
    with pytest.raises(HinfError, match='omega0_rad_s'):
        HinfConfig(omega0_rad_s=4.0)  # above the interference corner
    with pytest.raises(HinfError, match='adapt_warmup_s'):
        HinfConfig(adapt_warmup_s=100.0, adapt_window_s=50.0)
    with pytest.raises(ConfigError, match='design.xi'):
        from_mapping(_HinfConfig, {'xi': -1.0}, 'design')
    assert issubclass(HinfError, ConfigError)


def test_installed_params_file_matches_the_defaults() -> None:
    from pathlib import Path

    import yaml

    from hinf_filter.hinf_filter_node import HinfNodeConfig
    from wavecomp_common.ros_params import params_file_entry

    path = Path(__file__).resolve().parents[1] / 'config' / 'hinf_filter.yaml'
    params = yaml.safe_load(path.read_text())['hinf_filter']['ros__parameters']
    expected = {
        **params_file_entry(HinfNodeConfig()),
        **params_file_entry(_HinfConfig(), 'design.'),
    }
    assert params == expected
