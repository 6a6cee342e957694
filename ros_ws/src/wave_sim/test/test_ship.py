"""Deck motion: direct mode = the surface at the moving point, vessel mode = closed-form RAOs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from wave_sim.sea import SeaConfig, SeaError, WaveField
from wave_sim.ship import KNOT_MPS, DeckMotionModel, ShipConfig, ShipError, second_order_rao
from wave_sim.spectra import G, ittc_single_tp
from wavecomp_common.config import ConfigError

BUOY = '/work/shared/data/datawell_dwr_2005/heave.csv'


def fit_harmonic(t: np.ndarray, x: np.ndarray, w: float) -> tuple[float, float]:
    """Least-squares R, psi of x ≈ R cos(w t + psi) (plus a constant)."""
    m = np.column_stack([np.cos(w * t), -np.sin(w * t), np.ones_like(t)])
    c, *_ = np.linalg.lstsq(m, x, rcond=None)
    return float(math.hypot(c[0], c[1])), float(math.atan2(c[1], c[0]))


def rao_closed_form(w_e: float, period: float, zeta: float) -> tuple[float, float]:
    """Textbook steady-state gain and phase of x'' + 2ζωn x' + ωn² x = ωn² u."""
    r = w_e / (2 * math.pi / period)
    return 1.0 / math.sqrt((1 - r**2) ** 2 + (2 * zeta * r) ** 2), -math.atan2(
        2 * zeta * r, 1 - r**2
    )


def plane_fit(kx: float, ky: float, length: float, beam: float) -> tuple[complex, complex, complex]:
    """Least-squares plane c0 + sx x + sy y of exp(-j(kx x + ky y)) over the L x B waterplane,
    sampled on a 401 x 101 midpoint grid (independent of the sinc / Gs closed forms)."""
    x = (np.arange(401) + 0.5) / 401 * length - length / 2
    y = (np.arange(101) + 0.5) / 101 * beam - beam / 2
    xx, yy = (v.ravel() for v in np.meshgrid(x, y))
    m = np.column_stack([np.ones_like(xx), xx, yy])
    c, *_ = np.linalg.lstsq(m, np.exp(-1j * (kx * xx + ky * yy)), rcond=None)
    return complex(c[0]), complex(c[1]), complex(c[2])


def wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


# ------------------------------------------------------------------ config


@pytest.mark.parametrize(
    'kwargs,words',
    [
        ({'mode': 'raft'}, ['mode', "'raft'", 'vessel']),
        ({'speed_kn': 50.0}, ['speed_kn', '50.0', '[0.0, 40.0] kn']),
        ({'roll_damping': 0.0}, ['roll_damping', '0.0', '[0.01, 2.0]']),
        ({'length_m': 0.5}, ['length_m', '0.5', '[1.0, 400.0] m']),
    ],
)
def test_invalid_ship_config(kwargs, words):
    with pytest.raises(ShipError) as ei:
        ShipConfig(**kwargs)
    assert isinstance(ei.value, ConfigError)
    for w in words:
        assert w in str(ei.value)


def test_rao_function_closed_form():
    for w in (0.3, 1.0, 2.0, 5.0):
        g, ph = rao_closed_form(w, 3.0, 0.2)
        h = complex(second_order_rao(w, 3.0, 0.2))
        assert abs(h) == pytest.approx(g, rel=1e-12) and np.angle(h) == pytest.approx(ph, abs=1e-12)
    assert abs(complex(second_order_rao(2 * math.pi / 3.0, 3.0, 0.2))) == pytest.approx(1 / 0.4)
    assert complex(second_order_rao(-1.3, 3.0, 0.2)) == pytest.approx(
        complex(second_order_rao(1.3, 3.0, 0.2)).conjugate()
    )


# ------------------------------------------------------------------ vessel mode, one component


@pytest.mark.parametrize(
    'heading,speed,omega',
    [(120.0, 8.0, 1.0), (180.0, 8.0, 1.4), (90.0, 0.0, 0.9), (20.0, 20.0, 1.6)],
    ids=['bow_quartering', 'head', 'beam', 'following_negative_we'],
)
def test_single_component_vessel_response_is_closed_form_rao(heading, speed, omega):
    # Acceptance: a sinusoidal sea gives RAO amplitude and phase within 1% (here: amplitude
    # within 1% relative, phase within 0.01 rad). The reference is built from the textbook
    # gain/phase and a numerical least-squares plane fit over the waterplane.
    a, phi = 0.4, 0.7
    ship = ShipConfig(heading_deg=heading, speed_kn=speed)
    field = WaveField([a], [omega], [phi], [0.0])
    model = DeckMotionModel(SeaConfig(), ship, seed=0, field=field)
    k, u, mu = omega**2 / G, speed * KNOT_MPS, math.radians(heading)
    w_e = omega - k * u * math.cos(mu)
    kx, ky = k * math.cos(mu), -k * math.sin(mu)
    assert model.encounter_omegas[0] == pytest.approx(w_e, rel=1e-12)
    c0, sx, sy = plane_fit(kx, ky, ship.length_m, ship.beam_m)
    excitation = {0: a * c0, 1: a * sy, 2: -a * sx}  # heave, roll (= +slope y), pitch (= -slope x)
    dyn = {
        0: (ship.heave_period_s, ship.heave_damping),
        1: (ship.roll_period_s, ship.roll_damping),
        2: (ship.pitch_period_s, ship.pitch_damping),
    }
    t = np.linspace(0.0, 120.0, 2401)
    x = model.motion(t)
    for dof in range(3):
        gain, lag = rao_closed_form(w_e, *dyn[dof])
        amp_ref = abs(excitation[dof]) * gain
        if amp_ref < 1e-9:  # e.g. roll in head seas
            assert np.max(np.abs(x[:, dof])) < 1e-9
            continue
        amp, psi = fit_harmonic(t, x[:, dof], w_e)
        assert amp == pytest.approx(amp_ref, rel=0.01), dof
        assert wrap(psi - (phi + np.angle(excitation[dof]) + lag)) == pytest.approx(
            0.0, abs=0.01
        ), dof
    # the motion repeats exactly with the encounter period
    period = 2 * math.pi / abs(w_e)
    np.testing.assert_allclose(model.motion(t + period), x, atol=1e-9)
    assert model.dominant_frequency_hz == pytest.approx(abs(w_e) / (2 * math.pi), rel=1e-12)


def test_single_component_heave_matches_ode_integration():
    # Independent of the RAO formula: integrate x'' + 2ζωn x' + ωn² x = ωn² u(t) with
    # u = the hull-averaged wave at the moving point; after 10 decay times (ζωn t > 10) the
    # transient is < 1e-4 of the response. Tolerance 1% of the amplitude.
    ship = ShipConfig(heading_deg=180.0, speed_kn=8.0)
    a, omega, phi = 0.3, 1.2, 0.2
    model = DeckMotionModel(SeaConfig(), ship, 0, WaveField([a], [omega], [phi]))
    k = omega**2 / G
    w_e = omega + k * ship.speed_mps
    c0 = math.sin(k * ship.length_m / 2) / (k * ship.length_m / 2)  # sinc(kL/2) in head seas
    wn, z = 2 * math.pi / ship.heave_period_s, ship.heave_damping

    def rhs(t, y):
        u = a * c0 * math.cos(w_e * t + phi)
        return [y[1], wn**2 * (u - y[0]) - 2 * z * wn * y[1]]

    t_end = 10.0 / (z * wn) + 20.0
    t = np.linspace(t_end - 20.0, t_end, 401)
    sol = solve_ivp(rhs, (0.0, t_end), [0.0, 0.0], t_eval=t, rtol=1e-10, atol=1e-12)
    heave = model.motion(t)[:, 0]
    assert np.max(np.abs(sol.y[0] - heave)) < 0.01 * np.max(np.abs(heave))


def test_hull_averaging_off_gives_point_excitation():
    ship = ShipConfig(heading_deg=180.0, speed_kn=0.0, hull_averaging=False)
    model = DeckMotionModel(SeaConfig(), ship, 0, WaveField([0.5], [1.0], [0.0]))
    gain, _ = rao_closed_form(1.0, ship.heave_period_s, ship.heave_damping)
    assert abs(model.component_response()[0, 0]) == pytest.approx(0.5 * gain, rel=1e-12)
    k = 1.0 / G  # pitch excitation = point slope k a in head seas
    gain_p, _ = rao_closed_form(1.0, ship.pitch_period_s, ship.pitch_damping)
    assert abs(model.component_response()[0, 2]) == pytest.approx(k * 0.5 * gain_p, rel=1e-12)


# ------------------------------------------------------------------ direct mode


def test_direct_mode_heave_is_surface_at_reference_point_and_deck_is_tangent():
    sea = SeaConfig(spreading_s=6.0, direction_deg=25.0, n_components=128)
    ship = ShipConfig(mode='direct', heading_deg=150.0, speed_kn=8.0)
    model = DeckMotionModel(sea, ship, seed=4)
    t = np.linspace(0.0, 300.0, 1201)
    m = model.motion(t)
    x, y = model.reference_point(t)
    psi = math.radians(25.0 + 150.0)
    np.testing.assert_allclose(x, ship.speed_mps * t * math.cos(psi), rtol=1e-12)
    # heave = world-frame elevation at the moving point (different evaluation path): "exactly"
    # means to rounding of phases up to ~500 rad -> 1e-10 m
    np.testing.assert_allclose(m[:, 0], model.field.elevation(t, x, y), atol=1e-10)
    np.testing.assert_allclose(m[:, 0], model.elevation(t), atol=1e-12)
    # the deck's z axis (R = Rz(psi) Ry(pitch) Rx(roll)) is the surface normal (-gx, -gy, 1)/|.|
    gx, gy = model.field.slopes(t, x, y)
    normal = np.column_stack([-gx, -gy, np.ones_like(gx)])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    rot = Rotation.from_euler('xyz', np.column_stack([m[:, 1], m[:, 2], np.full_like(t, psi)]))
    np.testing.assert_allclose(rot.apply([0.0, 0.0, 1.0]), normal, atol=1e-10)
    assert np.std(m[:, 1]) > 0.01 and np.std(m[:, 2]) > 0.01  # both angles excited


def test_direct_footprint_averages_the_slopes_only():
    sea = SeaConfig(n_components=64)
    point = DeckMotionModel(sea, ShipConfig(mode='direct', speed_kn=0.0), 1)
    foot = DeckMotionModel(sea, ShipConfig(mode='direct', speed_kn=0.0, direct_footprint=True), 1)
    t = np.linspace(0.0, 600.0, 2401)
    mp, mf = point.motion(t), foot.motion(t)
    np.testing.assert_array_equal(mp[:, 0], mf[:, 0])
    assert np.std(mf[:, 2]) < 0.5 * np.std(mp[:, 2])


@pytest.mark.parametrize('mode', ['vessel', 'direct'])
def test_velocity_is_the_derivative_and_shapes(mode):
    model = DeckMotionModel(
        SeaConfig(n_components=64, spreading_s=3.0), ShipConfig(mode=mode), seed=2
    )
    t = np.linspace(0.0, 100.0, 301)
    h = 1e-5
    fd = (model.motion(t + h) - model.motion(t - h)) / (2 * h)
    # central difference error ~ h^2 x''' ~ 1e-10 of signals ~1e-2..1; rounding ~ eps/h ~ 1e-11
    np.testing.assert_allclose(model.velocity(t), fd, atol=1e-6 * max(1.0, np.abs(fd).max()))
    assert model.motion(3.0).shape == (3,) and model.velocity(3.0).shape == (3,)
    assert model.motion(t).shape == (301, 3)
    assert model.motion(np.zeros((2, 4))).shape == (2, 4, 3)
    assert model.elevation(3.0).shape == () and model.elevation(t).shape == (301,)
    # a pure function of t: evaluation order and batching do not matter
    np.testing.assert_allclose(model.motion(t[::-1])[::-1], model.motion(t), atol=1e-12)
    np.testing.assert_allclose(model.motion(t[7]), model.motion(t)[7], atol=1e-12)


def test_seeded_models_are_identical():
    t = np.linspace(0.0, 50.0, 11)
    a = DeckMotionModel(SeaConfig(), ShipConfig(), 3).motion(t)
    b = DeckMotionModel(SeaConfig(), ShipConfig(), 3).motion(t)
    assert np.array_equal(a, b)


def test_default_vessel_in_beaufort_4_is_plausible():
    # Plausibility bounds from the issue (not a closed form): heave std 0.1-0.35 m, roll/pitch a
    # few degrees at most; dominant encounter frequency of a 5 s sea met at 8 kn, 0.1-0.5 Hz.
    model = DeckMotionModel(SeaConfig(), ShipConfig(), seed=1)
    m = model.motion(np.arange(0.0, 1800.0, 0.25))
    assert 0.1 <= m[:, 0].std() <= 0.35
    assert 0.0 < np.degrees(m[:, 1].std()) < 3.0 and 0.5 < np.degrees(m[:, 2].std()) < 3.0
    assert 0.1 < model.dominant_frequency_hz < 0.5


def test_dominant_frequency_of_a_fixed_point_is_the_spectral_peak():
    # direct mode at U = 0: the heave spectrum is S itself, peak 1/Tp (Eq. 26: Tp = 5.00 sqrt(Hs)).
    # Bins of 0.005 rad/s refined by a parabola: 1e-4 Hz is 1/8 of a bin.
    for hs in (0.5, 1.0, 2.0):
        model = DeckMotionModel(SeaConfig(hs_m=hs), ShipConfig(mode='direct', speed_kn=0.0), seed=1)
        assert model.dominant_frequency_hz == pytest.approx(1 / ittc_single_tp(hs), abs=1e-4)
    calm = DeckMotionModel(SeaConfig(preset='beaufort_0'), ShipConfig(), seed=1)
    assert calm.dominant_frequency_hz > 0.0
    assert np.all(calm.motion(np.arange(5.0)) == 0.0)


# ------------------------------------------------------------------ measured record


def test_record_mode_with_angles(tmp_path):
    p = tmp_path / 'deck.csv'
    t = np.arange(0.0, 60.0, 0.5)
    heave, roll, pitch = 0.3 * np.sin(0.8 * t), 2.0 * np.cos(0.5 * t), -1.0 * np.sin(0.6 * t)
    np.savetxt(
        p,
        np.column_stack([t, heave, roll, pitch]),
        delimiter=',',
        header='t_s,heave_m,roll_deg,pitch_deg',
        comments='',
    )
    sea = SeaConfig(record_csv=str(p), record_start_s=10.0)
    model = DeckMotionModel(sea, ShipConfig(mode='vessel'), seed=0)  # RAOs not applied to records
    m = model.motion(t[20:100] - 10.0)
    np.testing.assert_allclose(m[:, 0], heave[20:100], atol=1e-12)  # the spline passes the samples
    np.testing.assert_allclose(m[:, 1], np.radians(roll[20:100]), atol=1e-12)
    np.testing.assert_allclose(m[:, 2], np.radians(pitch[20:100]), atol=1e-12)
    assert model.elevation(0.0) == pytest.approx(heave[20])
    # spline derivative vs the analytic derivative of the sampled sine (dt = 0.5 s, w = 0.8 rad/s:
    # cubic spline derivative error ~ (w dt)^3 w A / 24 ~ 1e-3 m/s)
    np.testing.assert_allclose(
        model.velocity(np.linspace(5.0, 40.0, 50))[:, 0],
        0.24 * np.cos(0.8 * (np.linspace(5.0, 40.0, 50) + 10.0)),
        atol=2e-3,
    )
    assert model.duration_s == pytest.approx(49.5)
    # past either end the end value is held with zero rate, and covers() says so
    assert model.covers([0.0, 49.5]) and not model.covers(55.0) and not model.covers(-10.5)
    np.testing.assert_allclose(
        model.motion(55.0), [heave[-1], np.radians(roll[-1]), np.radians(pitch[-1])], atol=1e-12
    )
    np.testing.assert_allclose(
        model.motion(-10.5), [heave[0], np.radians(roll[0]), np.radians(pitch[0])], atol=1e-12
    )
    np.testing.assert_array_equal(model.velocity(np.array([55.0, -10.5])), 0.0)
    with pytest.raises(SeaError, match='record_start_s'):
        DeckMotionModel(SeaConfig(record_csv=str(p), record_start_s=100.0), ShipConfig(), 0)
    with pytest.raises(ShipError, match='not both'):
        DeckMotionModel(sea, ShipConfig(), 0, field=WaveField([0.1], [1.0], [0.0]))


def test_record_mode_with_the_buoy_file():
    model = DeckMotionModel(SeaConfig(record_csv=BUOY, record_start_s=1800.0), ShipConfig(), seed=0)
    rec = model.record
    i = int(np.searchsorted(rec.t_s, 1800.0))
    m = model.motion(rec.t_s[i : i + 100] - 1800.0)
    np.testing.assert_allclose(m[:, 0], rec.heave_m[i : i + 100], atol=1e-9)
    assert np.all(m[:, 1:] == 0.0)  # no roll/pitch columns -> 0
    # README: Welch peak period 12.0 s, half-hourly Tp 10.0-13.3 s
    assert 1 / 14.0 < model.dominant_frequency_hz < 1 / 9.0


@pytest.mark.parametrize('froude', [False, True])
def test_record_scale_and_froude_time(tmp_path, froude):
    """λ scales heave (not angles); Froude also maps sim time t to record time t/√λ.

    Checked against the unscaled model read at the mapped times (same splines, so to 1e-12),
    and the rates against a central difference of the scaled motion (step 1e-4 s on a
    0.5 s-sampled spline: truncation ~h²·|x'''| ≈ 1e-8).
    """
    p = tmp_path / 'deck.csv'
    t = np.arange(0.0, 200.0, 0.5)
    heave, roll = 0.9 * np.sin(0.5 * t), 1.5 * np.cos(0.4 * t)
    np.savetxt(
        p,
        np.column_stack([t, heave, roll, 0 * t]),
        delimiter=',',
        header='t_s,heave_m,roll_deg,pitch_deg',
        comments='',
    )
    lam = 0.25
    raw = DeckMotionModel(SeaConfig(record_csv=str(p), record_start_s=20.0), ShipConfig(), 0)
    sea = SeaConfig(record_csv=str(p), record_start_s=20.0, record_scale=lam, record_froude=froude)
    model = DeckMotionModel(sea, ShipConfig(), 0)
    k = 1.0 / np.sqrt(lam) if froude else 1.0  # record seconds per sim second
    ts = np.linspace(0.0, 60.0, 301)
    want = raw.motion(ts * k) * np.array([lam, 1.0, 1.0])
    np.testing.assert_allclose(model.motion(ts), want, atol=1e-12)
    np.testing.assert_allclose(model.elevation(ts), want[:, 0], atol=1e-12)
    h = 1e-4
    fd = (model.motion(ts + h) - model.motion(ts - h)) / (2 * h)
    np.testing.assert_allclose(model.velocity(ts), fd, atol=1e-6)
    assert model.duration_s == pytest.approx((t[-1] - 20.0) / k)
    assert model.covers([0.0, model.duration_s - 1e-9]) and not model.covers(model.duration_s + 0.1)
    assert model.dominant_frequency_hz == pytest.approx(raw.dominant_frequency_hz * k)
