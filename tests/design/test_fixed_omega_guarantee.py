"""`higs design` and the fixed-omega_h loop certificate: the stronger certificate that covers the
delivered controller is used, and the result says which.

Independent references: the omega_h-free certificate of the same controller (certify_loop, which must
refuse it where the fixed-omega_h one is claimed), and the exact event-driven simulation of the
delivered loop (higs_cli.sim.continuous), which knows nothing of either certificate.
"""

from __future__ import annotations

import numpy as np

import higs_cli
from higs_cli.controller import Controller
from higs_cli.io.files import load_plant
from higs_cli.loop import certify_loop
from higs_cli.sim.continuous import simulate_continuous
from higs_cli.sim.scenarios import Scenario
from higs_cli.verdicts import Guarantee, GuaranteeKind, LoopVerdict

W_SLOW = 22.36069634  # rad/s, the slower mode of noncollocated_chain2


def _decays(ss, ctrl) -> bool:
    tr = simulate_continuous(ss, ctrl, Scenario(kind="initial", duration_s=40 * 2 * np.pi / W_SLOW,
                                                x0=(1.0, 0.5, 0.0, 0.0)))
    n = len(tr.x) // 10
    return bool(np.linalg.norm(tr.x[-n:]) < 0.5 * np.linalg.norm(tr.x[:n]))


def test_forced_design_beyond_the_omega_free_range_carries_the_fixed_omega_guarantee():
    """Forced design with K_h = 0.05 x the LMI gain (33.3, just past the omega_h-free limit 33.0) at
    omega_h = the slow mode: the omega_h-free certificate refuses it, the fixed-omega_h one certifies it
    at that omega_h, and the design says so (guarantee key, entry kind, note); the exact loop decays."""
    r = higs_cli.design("noncollocated_chain2", force=True, omega_h=(W_SLOW,), gain_fraction=0.05)
    c = r.controller
    assert c.omega_h == (W_SLOW,)
    p = load_plant("noncollocated_chain2")
    free = certify_loop(p, Controller("higs", c.k_h, c.omega_h), engine="continuous", gain_range=False)
    assert free.verdict != LoopVerdict.CERTIFIED  # the omega_h-free certificate is never claimed for it
    assert r.guarantee == Guarantee.LOOP_CONTINUOUS_FIXED_OMEGA_H and c.extra["guarantee"] == r.guarantee
    g = r.guarantees[0]
    assert g["kind"] == GuaranteeKind.LOOP_CERTIFICATE_FIXED_OMEGA_H and "delivered omega_h only" in g["text"]
    assert r.loop_check.fixed_omega_h and r.loop_check.to_dict()["certificate"] == "fixed_omega_h"
    assert r.loop_check.margin > 0
    assert any("certified for the delivered omega_h only" in n for n in r.notes)
    assert not any(w.startswith("NO STABILITY") for w in r.warnings)
    assert _decays(p.ss, c)


def test_designed_controller_keeps_the_omega_free_certificate():
    """The default design is covered by the omega_h-free certificate (every omega_h): the stronger one."""
    r = higs_cli.design("noncollocated_chain2")
    assert r.guarantee == Guarantee.LOOP_CONTINUOUS and not r.loop_check.fixed_omega_h
    assert r.guarantees[0]["kind"] == GuaranteeKind.LOOP_CERTIFICATE
    assert r.loop_check.to_dict()["certificate"] == "omega_h_free"


def test_forced_design_with_a_higs_specific_instability_carries_no_guarantee():
    """K_h = 0.75 x the LMI gain (0.5 / G(0)) at 300 x the slow mode: the gain-mode loop is stable but
    the hybrid loop grows in the exact simulation; neither certificate is claimed."""
    r = higs_cli.design("noncollocated_chain2", force=True, omega_h=(300 * W_SLOW,), gain_fraction=0.75)
    p = load_plant("noncollocated_chain2")
    assert not _decays(p.ss, r.controller)
    assert r.guarantee == Guarantee.NONE and r.guarantees[0]["kind"] == GuaranteeKind.NONE
    assert not r.loop_check.certified
