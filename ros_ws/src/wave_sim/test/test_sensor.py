"""Motion sensor: noise std, interference tones above 0.5 Hz, bias, the delay applied exactly."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from wave_sim.sensor import MotionSensor, SensorConfig, SensorError, applied_delay_s, ticks
from wavecomp_common.config import ConfigError

QUIET = dict(
    noise_heave_m=0.0,
    noise_angle_deg=0.0,
    interference_amp_heave_m=0.0,
    interference_amp_angle_deg=0.0,
    delay_s=0.0,
)


def run(sensor: MotionSensor, truth: np.ndarray, dt: float) -> np.ndarray:
    return np.array([sensor.measure(k * dt, x) for k, x in enumerate(truth)])


def test_white_noise_std_and_bias():
    # N = 20000 samples: std of a sample std is sigma/sqrt(2N) = 0.5%; tolerance 3% (6 sigma).
    # Mean: standard error sigma/sqrt(N) = 3.5e-5 m; tolerance 5 standard errors.
    cfg = SensorConfig(
        **{
            **QUIET,
            'noise_heave_m': 0.005,
            'noise_angle_deg': 0.02,
            'bias_heave_m': 0.03,
            'bias_angle_deg': -0.5,
        }
    )
    y = run(MotionSensor(cfg, 0.01, seed=3), np.zeros((20000, 3)), 0.01)
    assert y[:, 0].std() == pytest.approx(0.005, rel=0.03)
    np.testing.assert_allclose(y[:, 1:].std(axis=0), math.radians(0.02), rtol=0.03)
    assert y[:, 0].mean() == pytest.approx(0.03, abs=5 * 0.005 / math.sqrt(20000))
    np.testing.assert_allclose(
        y[:, 1:].mean(axis=0), math.radians(-0.5), atol=5 * math.radians(0.02) / math.sqrt(20000)
    )
    assert (
        abs(np.corrcoef(y[:-1, 0], y[1:, 0])[0, 1]) < 0.03
    )  # white: lag-1 correlation ~ N(0, 1/N)


def test_interference_tones_are_exact_and_above_half_hertz():
    # dt = 0.01 s, N = 1000 -> bins of exactly 0.1 Hz, so 0.9, 1.7, 3.3 Hz fall on bins and the
    # DFT amplitude 2|X_k|/N equals the tone amplitude to rounding (1e-9).
    cfg = SensorConfig(
        **{**QUIET, 'interference_amp_heave_m': 0.05, 'interference_amp_angle_deg': 0.2}
    )
    n, dt = 1000, 0.01
    y = run(MotionSensor(cfg, dt, seed=5), np.zeros((n, 3)), dt)
    f = np.fft.rfftfreq(n, dt)
    for dof, amp in ((0, 0.05), (1, math.radians(0.2)), (2, math.radians(0.2))):
        a = 2 * np.abs(np.fft.rfft(y[:, dof])) / n
        peaks = np.sort(f[np.argsort(a)[-3:]])
        np.testing.assert_allclose(peaks, [0.9, 1.7, 3.3], atol=1e-9)
        assert np.all(peaks > 0.5)
        np.testing.assert_allclose(a[np.isin(np.round(f, 6), [0.9, 1.7, 3.3])], amp, rtol=1e-9)
        assert a[f < 0.5].max() < 1e-12
        assert y[:, dof].std() == pytest.approx(amp * math.sqrt(3 / 2), rel=1e-9)  # rms of 3 tones


@pytest.mark.parametrize(
    'delay,dt,expected', [(0.01, 0.01, 1), (0.03, 0.01, 3), (0.0, 0.02, 0), (0.16, 0.02, 8)]
)
def test_a_delay_of_whole_ticks_shifts_by_whole_samples(delay, dt, expected):
    assert ticks(delay, dt) == expected
    sensor = MotionSensor(SensorConfig(**{**QUIET, 'delay_s': delay}), dt, seed=0)
    assert sensor.effective_delay_s == delay == applied_delay_s(delay)
    truth = np.zeros((40, 3))
    truth[10:] = [0.5, 0.1, -0.1]  # step at tick 10
    y = run(sensor, truth, dt)
    np.testing.assert_array_equal(y[: 10 + expected], 0.0)
    np.testing.assert_array_equal(y[10 + expected :], truth[10 : 40 - expected])


def run_fine(
    sensor: MotionSensor, truth: Callable[[np.ndarray], np.ndarray], n_ticks: int
) -> tuple[np.ndarray, int]:
    """The simulator's way: true samples on the fine grid between ticks, only those the sensor wants."""
    per, h = sensor.per_tick, sensor.truth_dt_s
    out, reads = [], 0
    for k in range(n_ticks):
        if k > 0:
            for i in range(1, per):  # substeps of the step from tick k-1 to tick k
                t = ((k - 1) * per + i) * h
                if sensor.wants(t):
                    sensor.record(t, truth(np.array(t)))
                    reads += 1
        out.append(sensor.measure(k * per * h, truth(np.array(k * per * h))))
    return np.array(out), reads


def ramp(t: np.ndarray) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    return np.stack([0.3 + 0.7 * t, -0.02 + 0.05 * t, 0.01 - 0.03 * t], axis=-1)


@pytest.mark.parametrize('delay', [0.01, 0.014, 0.037, 0.5, 0.02])
def test_a_fractional_delay_is_applied_exactly(delay):
    # 50 Hz ticks, 250 Hz true samples: the reading of a ramp is the ramp at t_k - delay, to rounding
    sensor = MotionSensor(
        SensorConfig(**{**QUIET, 'delay_s': delay}), 0.02, seed=0, truth_dt_s=0.004
    )
    y, reads = run_fine(sensor, ramp, 200)
    t = np.arange(200) * 0.02
    expected = ramp(np.maximum(t - delay, 0.0))  # before t = 0 the deck stood at its start pose
    np.testing.assert_allclose(y, expected, rtol=0, atol=1e-12)
    assert sensor.effective_delay_s == delay
    assert reads <= 2 * 199  # at most the two samples around t_k - delay per tick


def test_a_sinusoid_through_the_fractional_delay_is_within_the_interpolation_bound():
    # delay 10 ms on a 4 ms grid: r = 0.5, the worst case, error <= A (w h)^2 / 8 and reached at the peaks
    a, w, h = 0.8, 2 * math.pi * 1.0, 0.004
    sensor = MotionSensor(SensorConfig(**{**QUIET, 'delay_s': 0.01}), 0.02, seed=0, truth_dt_s=h)

    def sine(t: np.ndarray) -> np.ndarray:
        return np.stack([a * np.sin(w * t), 0 * t, 0 * t], axis=-1)

    y, _ = run_fine(sensor, sine, 500)
    t = np.arange(500) * 0.02
    err = np.abs(y[1:, 0] - a * np.sin(w * (t[1:] - 0.01)))
    bound = a * (w * h) ** 2 / 8
    assert err.max() <= bound * (1 + 1e-9)
    assert err.max() >= 0.9 * bound  # it interpolates (a whole-sample delay errs by ~A w h/2)


def test_a_wanted_sample_that_never_came_is_an_error():
    sensor = MotionSensor(
        SensorConfig(**{**QUIET, 'delay_s': 0.01}), 0.02, seed=0, truth_dt_s=0.004
    )
    sensor.measure(0.0, np.zeros(3))
    assert [sensor.wants(i * 0.004) for i in range(1, 5)] == [False, True, True, False]
    with pytest.raises(SensorError, match='never recorded'):
        sensor.measure(0.02, np.zeros(3))
    with pytest.raises(SensorError, match='whole multiple'):
        MotionSensor(SensorConfig(), 0.02, seed=0, truth_dt_s=0.003)


def test_noise_and_interference_draw_order_is_the_seed_s():
    # phases first (3 x m uniforms), then 3 standard normals per tick: exactly as before the exact delay
    cfg = SensorConfig(delay_s=0.01)
    sensor = MotionSensor(cfg, 0.02, seed=4, truth_dt_s=0.004)
    y, _ = run_fine(sensor, ramp, 50)
    rng = np.random.default_rng(4)
    phases = rng.uniform(0.0, 2.0 * math.pi, (3, 3))
    t = np.arange(50) * 0.02
    sigma = np.array(
        [cfg.noise_heave_m, math.radians(cfg.noise_angle_deg), math.radians(cfg.noise_angle_deg)]
    )
    amp = np.array(
        [
            cfg.interference_amp_heave_m,
            math.radians(cfg.interference_amp_angle_deg),
            math.radians(cfg.interference_amp_angle_deg),
        ]
    )
    tones = amp * np.sin(
        2 * math.pi * t[:, None, None] * np.array(cfg.interference_freqs_hz) + phases
    ).sum(axis=-1)
    noise = sigma * np.array([rng.standard_normal(3) for _ in t])
    np.testing.assert_allclose(
        y, ramp(np.maximum(t - 0.01, 0.0)) + noise + tones, rtol=0, atol=1e-12
    )


def test_before_the_line_fills_the_first_sample_is_held():
    sensor = MotionSensor(SensorConfig(**{**QUIET, 'delay_s': 0.05}), 0.01, seed=0)
    y = run(sensor, np.column_stack([np.arange(10.0), np.zeros(10), np.zeros(10)]), 0.01)
    np.testing.assert_array_equal(y[:, 0], [0, 0, 0, 0, 0, 0, 1, 2, 3, 4])


def test_seeded_and_reset_reproduces():
    cfg = SensorConfig()
    truth = np.zeros((50, 3))
    s = MotionSensor(cfg, 0.01, seed=8)
    a = run(s, truth, 0.01)
    s.reset()
    b = run(s, truth, 0.01)
    c = run(MotionSensor(cfg, 0.01, seed=9), truth, 0.01)
    assert np.array_equal(a, b) and not np.allclose(a, c)


@pytest.mark.parametrize(
    'kwargs,words',
    [
        (
            {'interference_freqs_hz': (0.3, 1.0)},
            ['interference_freqs_hz[0]', '0.3', '[0.5, 100.0] Hz'],
        ),
        ({'noise_heave_m': -0.1}, ['noise_heave_m', '-0.1', '[0.0, 1.0] m']),
        ({'delay_s': 2.0}, ['delay_s', '2.0', '[0.0, 1.0] s']),
    ],
)
def test_invalid_config(kwargs, words):
    with pytest.raises(SensorError) as ei:
        SensorConfig(**kwargs)
    assert isinstance(ei.value, ConfigError)
    for w in words:
        assert w in str(ei.value)


def test_tone_above_nyquist_is_rejected():
    with pytest.raises(SensorError, match='Nyquist'):
        MotionSensor(SensorConfig(interference_freqs_hz=(30.0,)), 0.02, seed=0)
    with pytest.raises(SensorError, match='dt_s'):
        MotionSensor(SensorConfig(), -1.0, seed=0)
