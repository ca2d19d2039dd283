"""Replaying real guiding nights: reading PHD2 guide logs, rebuilding each section's
open-loop error, and guiding it again with other controllers (PHD2's own rules included).

`read_guide_log` is the entry point for anything that reads a PHD2 guide log.
"""

from donutguide.guide.replay.log import GuideLog, LogSection, read_guide_log

__all__ = ["GuideLog", "LogSection", "read_guide_log"]
