"""A certificate at gain c K (c >= 1) gives one at K, in closed form (both engines).

So the certified scales of K_h form an interval (0, r]: see docs/loop_certificate_proof.md,
section 4, where each identity is derived (and checked symbolically in
tests/loop/test_derivation.py). The derived certificate is then re-checked like any other.
"""

from __future__ import annotations

import numpy as np


def continuous(c: float, tau, nu, tau_p, P):
    """(tau, nu, tau', P) at K from a continuous certificate at c K, c >= 1.

    M_dec at K with (c T, N) is M_dec at c K with (T, N) minus diag(0, (c - 1) T); M_pos at K with
    c T' is M_pos at c K with T' plus diag(0, (1 - 1/c) N K^-1 / 2 + (c - 1) T'). P and N unchanged."""
    if not c >= 1.0:
        raise ValueError(f"c: expected a scale >= 1, got {c}")
    return c * np.asarray(tau, float), np.asarray(nu, float), c * np.asarray(tau_p, float), np.asarray(P, float)


def discrete(c: float, k_h, n: int, a, b, mu, a_pos, P):
    """(a, b, mu, a', P) at K from a sampled certificate at c K, c >= 1 (z = (x, h_k, ..., h_k-d)).

    S0 at c K is c S0 + (c - 1) h_k^2 at K (S1 likewise), and mu D at c K is mu D at K plus
    mu (1 - 1/c) / (2 k) (h_k+1^2 - h_k^2), a difference of W: adding mu (1 - 1/c) / (2 k) h_k^2 to
    W turns the decrease LMI at c K into an upper bound of the one at K."""
    if not c >= 1.0:
        raise ValueError(f"c: expected a scale >= 1, got {c}")
    k_h, mu = np.asarray(k_h, float), np.asarray(mu, float)
    P2 = np.array(P, float, copy=True)
    idx = n + np.arange(k_h.size)  # the h_k block of z
    P2[idx, idx] += mu * (1.0 - 1.0 / c) / (2.0 * k_h)
    return (c * np.asarray(a, float), c * np.asarray(b, float), mu, c * np.asarray(a_pos, float), P2)
