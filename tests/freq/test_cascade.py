"""Cascade DF and the event-driven element simulation against independent fine-step simulations."""

from __future__ import annotations

import numpy as np
import pytest

from higs_cli.freq import element as E


def fine_step_half_wave(stages, signal, N, J=128):
    """First harmonic of a chain of sampled HIGS (integrate-then-project), step pi/N in theta.

    ``stages`` = [(k, r), ...]; the output of a stage is the input of the next. Averaged over J
    sample offsets so that the first-order error is smooth in the step (Richardson works).
    """
    h = np.pi / N
    d = (np.arange(J) + 0.5) / J
    xs = [np.zeros(J) for _ in stages]
    sb, sa = np.zeros(J), np.zeros(J)
    for i in range(N + 1):
        th = (d + i) * h
        ok = th < np.pi
        sb += np.where(ok, xs[-1] * np.sin(th), 0)
        sa += np.where(ok, xs[-1] * np.cos(th), 0)
        inp, inp_next = signal(th), signal(th + h)
        new = []
        for (k, r), x in zip(stages, xs):
            v = x + h * r * inp
            xn = np.clip(v, np.minimum(0, k * inp_next), np.maximum(0, k * inp_next))
            new.append(xn)
            inp, inp_next = x, xn
        xs = new
    return (2 * h / np.pi) * (sb.mean() + 1j * sa.mean())


def richardson(stages, signal, N=4000):
    a, b = fine_step_half_wave(stages, signal, N), fine_step_half_wave(stages, signal, 2 * N)
    return 2 * b - a


@pytest.mark.parametrize("k1,k2,w1,w2", [(0.8, 0.5, 1000.0, 1500.0), (1.0, 0.2, 1000.0, 300.0),
                                          (1.0, 5.0, 1000.0, 100.0)])
def test_cascade_df_matches_fine_step_simulation(k1, k2, w1, w2):
    for w in (100.0, 1000.0, 10000.0):
        ref = richardson([(k1, w1 / w), (k2, w2 / w)], np.sin)
        assert abs(E.cascade_df(k1, k2, w1, w2, w) - ref) < 1e-6 * abs(ref)


def test_cascade_reduces_to_single_higs_when_a_stage_is_a_pure_gain():
    # omega -> infinity makes a HIGS a pure gain k (it reaches the sector edge at once and the
    # gain-mode condition omega e^2 > k e de/dt holds away from e = 0); the error falls like a power
    k1, k2, w1, w2 = 0.8, 0.5, 1000.0, 300.0
    w = np.array([100.0, 1000.0, 5000.0])
    errs2 = [np.max(np.abs(E.cascade_df(k1, k2, w1, big, w) - k2 * E.describing_function(k1, w1, w))
                    / np.abs(k2 * E.describing_function(k1, w1, w))) for big in (1e5, 1e6, 1e7)]
    errs1 = [np.max(np.abs(E.cascade_df(k1, k2, big, w2, w) - k1 * E.describing_function(k2, w2, w))
                    / np.abs(k1 * E.describing_function(k2, w2, w))) for big in (1e5, 1e6, 1e7)]
    for errs in (errs2, errs1):
        assert errs[-1] < 1e-7
        assert errs[1] < errs[0] / 50 and errs[2] < errs[1] / 50


def test_cascade_odd_harmonics_and_shape():
    H = E.cascade_harmonics_sim(1.0, 0.5, 1000.0, 1000.0, [500.0, 2000.0], (1, 3))
    assert H.shape == (2, 2)
    assert np.allclose(H[:, 0], E.cascade_df(1.0, 0.5, 1000.0, 1000.0, np.array([500.0, 2000.0])), rtol=0, atol=1e-15)
    assert E.cascade_df(1.0, 0.5, 1000.0, 1000.0, np.ones((2, 3))).shape == (2, 3)
    with pytest.raises(ValueError):
        E.cascade_harmonics_sim(1.0, 0.5, 1000.0, 1000.0, [1.0], (2,))


class _TwoTone:
    """e = sin(t) + 0.6 sin(3t): dips mid-wave, so the gain mode is left tangentially."""

    breaks = np.empty(0)

    @staticmethod
    def value(t):
        return np.sin(t) + 0.6 * np.sin(3 * t)

    @staticmethod
    def deriv(t):
        return np.cos(t) + 1.8 * np.cos(3 * t)

    @staticmethod
    def idiff(t, ta):
        return (np.cos(ta) - np.cos(t)) + 0.2 * (np.cos(3 * ta) - np.cos(3 * t))


def test_tangential_exit_path_against_fine_step_simulation():
    k, r = 1.0, 1.0
    resp = E._simulate(k, r, _TwoTone, 0.0, np.pi, 0.0)
    assert resp.gain == [False, True, False, True]  # int, gain, tangential exit to int, gain
    # the exit happens where omega_h e = k_h de/dt (dwell condition of docs/theory.md §7)
    t_exit = resp.ta[2]
    assert r * _TwoTone.value(t_exit) == pytest.approx(k * _TwoTone.deriv(t_exit), abs=1e-12)
    th = np.linspace(0, np.pi, 5001)
    u, e = resp.value(th), _TwoTone.value(th)
    assert np.all(u * e >= -1e-15) and np.all(u * u <= k * u * e + 1e-15)
    sim = E._project(resp, 0.0, np.pi, (1,), 2 / np.pi)[0]
    ref = richardson([(k, r)], _TwoTone.value)
    assert abs(sim - ref) < 1e-6 * abs(ref)
