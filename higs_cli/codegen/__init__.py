"""``higs codegen``: a controller file as C code for the real-time target.

Functional core: :func:`generate` returns ``{file name: text}``; the shell writes the files.
The double build is bit-identical to the discrete engine (shared operation order, see
:mod:`higs_cli.sim.kernels` and docs/codegen.md).
"""

from __future__ import annotations

from higs_cli.codegen.core import generate
from higs_cli.codegen.spec import ControllerSpec, LoopSpec, check_prefix, controller_spec, loop_spec

__all__ = ["generate", "ControllerSpec", "LoopSpec", "check_prefix", "controller_spec", "loop_spec"]
