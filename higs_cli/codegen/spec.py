"""What the generated code needs, validated: the controller (:class:`ControllerSpec`) and, for the
loop test harness, the exact ZOH plant and the scenario's input sequence (:class:`LoopSpec`).

Every number here is the very double the discrete engine uses: ``t_omega_h = T * omega_h`` and
``Ad, Bd`` from :mod:`higs_cli.sim.sampled` (the one place they are formed), ``w`` from the scenario
at the sample instants.
"""

from __future__ import annotations

import keyword
import re
from dataclasses import dataclass

import numpy as np

from higs_cli.codegen.literals import REALS
from higs_cli.controller import Controller
from higs_cli.errors import InputError
from higs_cli.plant import Implementation, Plant
from higs_cli.sim.scenarios import Scenario

C_KEYWORDS = frozenset("""auto break case char const continue default do double else enum extern float for goto if
inline int long register restrict return short signed sizeof static struct switch typedef union unsigned void
volatile while _Alignas _Alignof _Atomic _Bool _Complex _Generic _Imaginary _Noreturn _Static_assert
_Thread_local""".split())
IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,40}\Z")


def check_prefix(prefix: str) -> str | None:
    """Why ``prefix`` cannot start the generated C names (None when it can)."""
    if not IDENT.match(prefix):
        return f"expected a C identifier (a letter or _, then letters, digits or _; at most 41), got {prefix!r}"
    if prefix in C_KEYWORDS or keyword.iskeyword(prefix):
        return f"expected a C identifier that is not a reserved word, got {prefix!r}"
    if prefix.startswith("__") or (prefix[0] == "_" and prefix[1:2].isupper()):
        return f"expected a C identifier not starting with __ or _ and a capital (reserved), got {prefix!r}"
    return None


@dataclass(frozen=True)
class ControllerSpec:
    """A controller as the generated code runs it (one sample per call of ``step``)."""

    prefix: str
    real: str                       # "double" | "float"
    type: str                       # higs | multi_higs | cascade_higs
    n_channels: int                 # measured outputs in = controller outputs out
    k_h: tuple[float, ...]          # one per HIGS state (cascade: k1, k2)
    omega_h: tuple[float, ...]
    tom: tuple[float, ...]          # T * omega_h, rounded once in double, as the engine has it
    sample_rate_hz: float
    delay_samples: int
    output_limit: tuple[float, ...] | None   # per channel, None = no saturation
    source: str                     # the controller file
    sha256: str                     # of the controller file's bytes
    name: str = ""

    @property
    def n_states(self) -> int:
        """Number of HIGS integrator states."""
        return len(self.k_h)


def controller_spec(ctrl: Controller, implementation: Implementation, *, prefix: str, real: str = "double",
                    source: str = "controller", sha256: str = "") -> ControllerSpec:
    """Validate ``ctrl`` with its (merged) ``implementation`` for code generation.

    Raises :class:`InputError` naming the controller file's field or the argument at fault.
    """
    bad = check_prefix(prefix)
    if bad:
        raise InputError("argument", "prefix", bad)
    if real not in REALS:
        raise InputError("argument", "real", f"expected one of {', '.join(REALS)}, got {real!r}")
    fs = implementation.sample_rate_hz
    if fs is None or not (np.isfinite(fs) and fs > 0):
        raise InputError(source, "implementation.sample_rate_hz",
                         "needed to generate code (a positive number, Hz; set it in the controller or plant file)")
    bad = ctrl.cascade_violations()
    if bad:
        raise InputError(source, "controller.omega_h", f"cascade NNI condition violated: {bad[0]}")
    from higs_cli.sim.sampled import t_omega_h

    tom = tuple(float(v) for v in t_omega_h(fs, ctrl.omega_h))
    nch = ctrl.n_channels
    limit = None
    if implementation.output_limit is not None:
        lim = [float(v) for v in implementation.output_limit]
        if len(lim) == 1:
            lim = lim * nch
        if len(lim) != nch:
            raise InputError(source, "implementation.output_limit",
                             f"expected 1 or {nch} values (one per channel), got {len(lim)}")
        if not all(np.isfinite(v) and v >= 0 for v in lim):
            raise InputError(source, "implementation.output_limit", "expected finite non-negative limits")
        limit = tuple(lim)
    for key, vals in (("k_h", ctrl.k_h), ("omega_h", tom)):
        if not all(np.isfinite(v) for v in vals):
            raise InputError(source, f"controller.{key}", "expected finite numbers")
    if real == "float" and not all(np.isfinite(np.float32(v)) for v in (*ctrl.k_h, *tom, *(limit or ()))):
        raise InputError(source, "controller", "a parameter overflows single precision (use real double)")
    return ControllerSpec(prefix=prefix, real=real, type=ctrl.type, n_channels=nch, k_h=tuple(map(float, ctrl.k_h)),
                          omega_h=tuple(map(float, ctrl.omega_h)), tom=tom, sample_rate_hz=float(fs),
                          delay_samples=implementation.delay, output_limit=limit, source=source, sha256=sha256,
                          name=ctrl.name)


@dataclass(frozen=True)
class LoopSpec:
    """The closed loop of the harness: exact ZOH plant, input segments, sample count."""

    Ad: np.ndarray
    Bd: np.ndarray
    C: np.ndarray
    seg_start: tuple[int, ...]      # w is constant from sample seg_start[j] on ...
    seg_w: np.ndarray               # ... at the row seg_w[j] (one column per plant input)
    n_samples: int
    pairwise: bool                  # False: the engine's sums are sequential from 0.0 (every shape, every back end)
    plant_name: str
    plant_source: str
    plant_sha256: str
    scenario: dict

    def w(self) -> np.ndarray:
        """The full input sequence, one row per sample."""
        w = np.empty((self.n_samples, self.seg_w.shape[1]))
        ends = (*self.seg_start[1:], self.n_samples)
        for j, (a, b) in enumerate(zip(self.seg_start, ends)):
            w[a:b] = self.seg_w[j]
        return w


def loop_spec(plant: Plant, spec: ControllerSpec, scenario: Scenario, *, sha256: str = "") -> LoopSpec:
    """The harness loop for ``plant`` and ``scenario`` with the numbers the discrete engine uses."""
    from higs_cli.io.names import comment_text  # the names go into C comments and the README
    from higs_cli.sim.sampled import sample_times, zoh_matrices

    src = plant.source_file or plant.name
    ss = plant.ss
    if ss is None:
        raise InputError(src, "state_space", "the loop test needs a state-space model (this plant has only FRD data)")
    if np.any(ss.D != 0):
        raise InputError(src, "state_space.D", "the sampled HIGS loop needs D = 0 (a feedthrough is an algebraic loop)")
    if ss.n_inputs != spec.n_channels or ss.n_outputs != spec.n_channels:
        raise InputError(spec.source, "controller.k_h", f"does not fit a plant with {ss.n_outputs} outputs x "
                         f"{ss.n_inputs} inputs")
    Ad, Bd = zoh_matrices(ss, spec.sample_rate_hz)
    t = sample_times(scenario, spec.sample_rate_hz)
    w = np.ascontiguousarray(scenario.input_at(t, ss.n_inputs), dtype=float)
    change = np.flatnonzero(np.any(w[1:] != w[:-1], axis=1)) + 1
    starts = (0, *map(int, change))
    pairwise = False   # the engine's sums are sequential from 0.0 for every shape (higs_cli.sim.kernels)
    return LoopSpec(Ad=np.asarray(Ad, float), Bd=np.asarray(Bd, float), C=np.asarray(ss.C, float),
                    seg_start=starts, seg_w=w[list(starts)], n_samples=int(t.size), pairwise=pairwise,
                    plant_name=comment_text(plant.name), plant_source=comment_text(src), plant_sha256=sha256, scenario=scenario.to_dict())
