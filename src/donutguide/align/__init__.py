"""Batch alignment of image series: every frame of a night or an archive measured."""

from donutguide.align.run import align_group, stacked_reference
from donutguide.align.series import Group, Member, discover, group_frames

__all__ = ["Group", "Member", "align_group", "discover", "group_frames", "stacked_reference"]
