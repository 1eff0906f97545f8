"""Event prediction of the EDMD kernels against numerical root finding."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from optiporous.packing import _edmd as K

L = np.array([50.0, 50.0, 50.0])


def _state(rng, gamma_scale=0.0):
    F = np.zeros((2, K.NF))
    F[0, K.PX : K.PZ + 1] = 25.0
    F[1, K.PX : K.PZ + 1] = 25.0 + rng.uniform(-1.5, 1.5, 3)
    F[:, K.VX : K.VZ + 1] = rng.standard_normal((2, 3))
    F[:, K.AR] = rng.uniform(0.2, 0.8, 2)
    return F


def _gap(F, t, sig0, gamma):
    """Surface gap of the pair at time(s) t (no wrap needed: the pair is far from the faces)."""
    t = np.asarray(t, float)[..., None]
    r = (F[0, :3] + F[0, 3:6] * t) - (F[1, :3] + F[1, 3:6] * t)
    return np.linalg.norm(r, axis=-1) - (F[0, K.AR] + F[1, K.AR]) * (sig0 + gamma * t[..., 0])


@pytest.mark.parametrize("gamma", [0.0, 0.05, 0.5])
def test_pair_time_is_the_first_contact(gamma):
    rng = np.random.default_rng(1)
    checked = 0
    for _ in range(600):
        F = _state(rng)
        sig0 = 0.5
        if _gap(F, 0.0, sig0, gamma) <= 0:
            continue
        t = K._pair_time(F, 0, 1, 0.0, L, sig0, gamma)
        ts = np.linspace(0, 20, 4001)
        g = _gap(F, ts, sig0, gamma)
        neg = np.nonzero(g <= 0)[0]
        if len(neg) == 0:
            assert t == np.inf or t > 20 * 0.999
            continue
        k = neg[0]
        t_ref = brentq(lambda x: float(_gap(F, x, sig0, gamma)), ts[k - 1], ts[k], xtol=1e-14)
        assert t == pytest.approx(t_ref, rel=1e-9, abs=1e-12)
        checked += 1
    assert checked > 15  # enough pairs that do meet within the window


def test_touching_and_approaching_collide_at_once_receding_never():
    F = np.zeros((2, K.NF))
    F[0, K.PX] = 10.0
    F[1, K.PX] = 10.0 + 1.0 - 1e-15  # inside contact by round-off
    F[:, K.AR] = 0.5
    F[0, K.VX], F[1, K.VX] = 1.0, -1.0  # approaching
    assert K._pair_time(F, 0, 1, 0.0, L, 1.0, 0.0) == 0.0
    F[0, K.VX], F[1, K.VX] = -1.0, 1.0  # receding
    assert K._pair_time(F, 0, 1, 0.0, L, 1.0, 0.0) == np.inf


@pytest.mark.parametrize("gamma", [0.0, 0.1, 2.0])
def test_exit_time_touches_bounding_sphere(gamma):
    rng = np.random.default_rng(2)
    for _ in range(100):
        F = np.zeros((1, K.NF))
        F[0, K.PX : K.PZ + 1] = 25.0 + rng.uniform(-0.1, 0.1, 3)
        F[0, K.XX : K.XZ + 1] = 25.0
        F[0, K.VX : K.VZ + 1] = rng.standard_normal(3)
        F[0, K.AR] = 0.5
        F[0, K.BR] = 0.9
        sig0 = 1.0
        t = K._exit_time(F, 0, 0.0, L, sig0, gamma)

        def h(x):
            p = F[0, :3] + F[0, 3:6] * x
            return np.linalg.norm(p - 25.0) + 0.5 * (sig0 + gamma * x) - 0.9

        t_ref = brentq(h, 0.0, 100.0, xtol=1e-14)
        # slightly early by design (factor 1 - 1e-9), never late
        assert t <= t_ref and t == pytest.approx(t_ref, rel=1e-8)
