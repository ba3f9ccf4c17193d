"""Loop certificate: is the closed loop of a plant (NI or not) with this HIGS stable, for every omega_h?

See docs/loop_certificate.md. Entry point: :func:`certify_loop`.
"""

from higs_cli.loop.core import certify_loop, default_engine

__all__ = ["certify_loop", "default_engine"]
