"""Families of plants: every device off the production line, not one model (docs/families.md).

``make_family`` resolves a plant file's ``family:`` block (:func:`higs_cli.io.family_files.load_family`);
``certify_family_ni`` and ``certify_family_loop`` decide NI and the continuous loop certificate for
every member.
"""

from higs_cli.family.certify import FamilyResult, Member, certify_family_loop, certify_family_ni
from higs_cli.family.model import Family, Mode, draw_members, make_family, member_plant

__all__ = ["Family", "FamilyResult", "Member", "Mode", "certify_family_loop", "certify_family_ni", "draw_members",
           "make_family", "member_plant"]
