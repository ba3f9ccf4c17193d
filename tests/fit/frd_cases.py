"""FRD data built from TRUE models, for the `higs fit` round-trip tests.

Every case keeps its true model, so a test compares the fit with the truth, never with itself:

- the frequency grid is a log grid plus nine points across each true resonance
  (``w (1 + zeta t)``, ``t = -4 .. 4``: three points inside the half-power band), 400-600 points
  in all, so every resonance is resolved however light its damping;
- the noise is 1 % complex Gaussian and relative per entry:
  ``G_data = G (1 + SIGMA (n1 + j n2) / sqrt 2)``, ``n1, n2 ~ N(0, 1)``, a fixed seed per case,
  so ``E|G_data - G|^2 = SIGMA^2 |G|^2`` and the relative misfit of the true model against the data
  has median ``SIGMA sqrt(ln 2) = 0.83 SIGMA``;
- responses are evaluated here by a plain dense solve, ``C (j w I - A)^-1 B + D``, not by
  ``higs_cli.lti.freqresp``.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np

from higs_cli.data import plants_dir
from higs_cli.io.files import load_plant
from higs_cli.lti.models import modal_plant
from higs_cli.plant import FrequencyData, StateSpace

SIGMA = 0.01            # relative noise level (rms of |noise| / |G|)
N_POINTS = 500          # target grid size (the issue asks for 400-600)
DELAY_S = 2e-6          # the transport delay added to the MEMS-like data
MEMS_BAND_RAD_S = (2 * np.pi * 100.0, 2 * np.pi * 25e3)  # the paper identified its model up to 25 kHz


# ------------------------------------------------------------------ truth from a model
def response(ss: StateSpace, omega: np.ndarray) -> np.ndarray:
    """``G(j w)`` of a state-space model, shape (nf, p, m), by one dense solve per frequency."""
    n = ss.A.shape[0]
    M = 1j * np.asarray(omega, float)[:, None, None] * np.eye(n)[None] - ss.A[None]
    X = np.linalg.solve(M, np.broadcast_to(ss.B, (len(omega),) + ss.B.shape).astype(complex))
    return ss.C[None] @ X + ss.D[None]


def true_modes(A: np.ndarray) -> list[tuple[float, float]]:
    """Distinct lightly damped (complex or lossless) pole pairs of ``A`` as ``(omega_n, zeta)``, sorted.

    Repeated poles of a non-minimal realization count once; poles at the origin and real poles are
    not resonances and are left out.
    """
    lam = np.linalg.eigvals(A)
    scale = max(np.abs(lam).max(initial=0.0), 1e-300)
    lam = lam[(lam.imag > 1e-9 * np.abs(lam)) & (np.abs(lam) > 1e-7 * scale)]  # no origin poles
    out: list[tuple[float, float]] = []
    for p in sorted(lam, key=abs):
        w, z = float(abs(p)), float(-p.real / abs(p))
        if not out or abs(w - out[-1][0]) > 1e-9 * w or abs(z - out[-1][1]) > 1e-6:
            out.append((w, z))
    return out


def lam_min(G: np.ndarray) -> np.ndarray:
    """``lambda_min(j (G - G^*))`` per frequency: negative where the response is not NI."""
    H = 1j * (G - np.conj(np.swapaxes(G, -1, -2)))
    return np.linalg.eigvalsh(H)[:, 0]


def grid(modes: list[tuple[float, float]], lo: float, hi: float, n: int = N_POINTS) -> np.ndarray:
    """A log grid on [lo, hi] with nine points across each resonance (lossless ones: around the pole)."""
    cluster = []
    for w, z in modes:
        if z > 0:
            cluster.append(w * (1 + z * np.arange(-4.0, 5.0)))
        else:  # a lossless pole: approach it to 0.1 %, never sample it
            off = np.array([1e-3, 2e-3, 5e-3, 1e-2, 2e-2])
            cluster.append(w * np.concatenate([1 - off, 1 + off]))
    cl = np.concatenate(cluster) if cluster else np.array([])
    cl = cl[(cl >= lo) & (cl <= hi)]
    w = np.unique(np.concatenate([np.geomspace(lo, hi, n - cl.size), cl]))
    keep = np.concatenate([[True], np.diff(w) > 1e-9 * w[1:]])
    return w[keep]


def add_noise(G: np.ndarray, seed: int, sigma: float = SIGMA) -> np.ndarray:
    rng = np.random.default_rng(seed)
    n = (rng.standard_normal(G.shape) + 1j * rng.standard_normal(G.shape)) / np.sqrt(2)
    return G * (1 + sigma * n)


@dataclass(frozen=True)
class Case:
    """One data set: the true model, the grid, the true (clean) and the noisy response."""

    name: str
    ss: StateSpace
    omega: np.ndarray
    clean: np.ndarray
    noisy: np.ndarray
    modes: tuple[tuple[float, float], ...]

    def frd(self, noisy: bool = True) -> FrequencyData:
        return FrequencyData(self.omega.copy(), (self.noisy if noisy else self.clean).copy(),
                             f"synthetic: {self.name}, {'1 % noise' if noisy else 'noise-free'}")

    @property
    def lam_min_true(self) -> np.ndarray:
        return lam_min(self.clean)


def make_case(name: str, ss: StateSpace, lo: float | None = None, hi: float | None = None, *,
              delay_s: float = 0.0, n: int = N_POINTS) -> Case:
    modes = true_modes(ss.A)
    ws = [w for w, _ in modes]
    lo = min(ws) / 5 if lo is None else lo
    hi = max(ws) * 5 if hi is None else hi
    w = grid(modes, lo, hi, n)
    assert 400 <= w.size <= 600, (name, w.size)
    G = response(ss, w) * np.exp(-1j * w * delay_s)[:, None, None]
    return Case(name, ss, w, G, add_noise(G, zlib.crc32(name.encode())), tuple(modes))


# ------------------------------------------------------------------ the models
def library_model(name: str) -> StateSpace:
    return load_plant(plants_dir() / f"{name}.yaml").ss


def mems_nearby_ni() -> StateSpace:
    """An NI model next to the printed MEMS model: its modal residues, symmetrised and made PSD.

    Each complex pole pair ``p, conj(p)`` of the printed model contributes
    ``(c1 s + c0) / (s^2 + 2 zeta w s + w^2)``. The s-term is a 1e-4 effect at the resonance; the
    model keeps ``w`` and ``zeta`` and replaces ``c0`` by the PSD part of its symmetric part (rank 1),
    which gives a collocated modal model ``phi phi^T / (s^2 + 2 zeta w s + w^2)``.
    """
    printed = library_model("mems_2dof")
    A, B, C = printed.A, printed.B, printed.C
    lam, V = np.linalg.eig(A)
    W = np.linalg.inv(V)
    omega, zeta, phi = [], [], []
    for i in np.where(lam.imag > 0)[0]:
        p = lam[i]
        r = np.outer(C @ V[:, i], W[i] @ B)
        c0 = -2 * (r * np.conj(p)).real
        ev, U = np.linalg.eigh(0.5 * (c0 + c0.T))
        omega.append(abs(p))
        zeta.append(-p.real / abs(p))
        phi.append(np.sqrt(ev[-1]) * U[:, -1])
    order = np.argsort(omega)
    return modal_plant(np.array(omega)[order], np.array(zeta)[order], np.array(phi)[order].T)


STRICT_LIBRARY = ("beam_pinned_5modes", "chain2_collocated", "chain3_collocated", "chain3_mimo_2x2",
                  "large_modal_4x4", "three_decade_modal")


def library_case(name: str) -> Case:
    return make_case(name, library_model(name))


def mems_case(delay_s: float = 0.0) -> Case:
    return make_case("mems_nearby_ni" + ("_delay" if delay_s else ""), mems_nearby_ni(), *MEMS_BAND_RAD_S,
                     delay_s=delay_s)
