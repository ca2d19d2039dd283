"""A whole guide log replayed through every controller: per section and for the night.

Each section is rebuilt (`rebuild`) and guided again, frame by frame at its own
times, by: donutguide's default controller, donutguide's plain PID, PHD2's defaults
(RA Hysteresis 0.1 / 0.7, Dec Resist Switch 100 % with FastSwitch, the minimum moves
the log's header states); beside them stand the log's own result and no guiding.
Every controller starts afresh at each section (a new guiding start).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

from donutguide.guide.replay.cadence import at_cadence
from donutguide.guide.replay.guiders import DonutguideGuider, PHD2Guider
from donutguide.guide.replay.log import GuideLog, LogSection
from donutguide.guide.replay.phd2_rules import defaults
from donutguide.guide.replay.rebuild import OpenLoop, rebuild
from donutguide.guide.replay.run import Run, logged, replay, unguided
from donutguide.guide.replay.stats import FIRST_MINUTES, Summary, part, summarise
from donutguide.settings import ControlSettings

__all__ = ["CONTROLLERS", "NightReplay", "SectionReplay", "replay_log", "replay_section"]

CONTROLLERS = ("donutguide", "pid", "phd2_default", "logged", "unguided")
PERIODS = ("all", "first_10_min", "rest")


def _min_moves(section: LogSection) -> tuple[float, float]:
    return tuple(
        float(facts.get("min_move", float("nan")))
        for facts in (section.ra_algorithm, section.dec_algorithm)
    )


def _phd2(section: LogSection) -> PHD2Guider:
    return PHD2Guider(section, *defaults(_min_moves(section)))


def guiders(
    settings: ControlSettings | None = None, backlash_dec_ms: float = 0.0
) -> dict[str, Callable]:
    """The replayed controllers, each a function of a section giving a fresh guider
    (ours told the Dec backlash replayed, as the guiding assistant would measure it)."""
    ours = settings or replace(ControlSettings(), dec_backlash_ms=backlash_dec_ms)
    pid = replace(settings or ControlSettings(), predictive=False)  # the original, as it is
    return {
        "donutguide": lambda s: DonutguideGuider(s, ours),
        "pid": lambda s: DonutguideGuider(s, pid),
        "phd2_default": _phd2,
    }


@dataclass(frozen=True)
class SectionReplay:
    """One section: its open-loop error and every controller's run."""

    open_loop: OpenLoop
    runs: dict[str, Run]

    @property
    def names(self) -> tuple[str, ...]:
        """The controllers replayed, in `CONTROLLERS` order."""
        return tuple(name for name in CONTROLLERS if name in self.runs)

    def parts(self, name: str, period: str):
        """The pooled-RMS sums of controller ``name`` over ``period`` of the section."""
        section = self.open_loop.section
        keep = ~section.settling
        early = section.time < FIRST_MINUTES * 60.0
        keep = keep & {"all": True, "first_10_min": early, "rest": ~early}[period]
        run = self.runs[name]
        return part(run.ra, run.dec, run.ra_ms, run.dec_ms, keep, section.plate_scale)

    def summary(self, name: str, period: str = "all") -> Summary:
        """RMS and pulses of controller ``name`` over ``period`` of this section."""
        return summarise([self.parts(name, period)])


@dataclass(frozen=True)
class NightReplay:
    """Every section of a log, replayed."""

    log: GuideLog
    sections: tuple[SectionReplay, ...]

    @property
    def names(self) -> tuple[str, ...]:
        """The controllers replayed in every section."""
        return self.sections[0].names if self.sections else ()

    def summary(self, name: str, period: str = "all") -> Summary:
        """The night's pooled RMS and pulse totals of controller ``name``."""
        return summarise([s.parts(name, period) for s in self.sections])

    def as_dict(self) -> dict:
        """The JSON the ``replay`` command prints."""
        return {
            "log": self.log.path,
            "night": _controllers(self),
            "sections": [
                {
                    "started": s.open_loop.section.started,
                    "frames": s.open_loop.section.frames,
                    "exposure_s": s.open_loop.section.exposure,
                    "plate_scale": s.open_loop.section.plate_scale,
                    **_controllers(s),
                }
                for s in self.sections
            ],
        }


def _controllers(replayed) -> dict:
    controllers = {}
    for name in replayed.names:
        entry = replayed.summary(name).as_dict()
        for period in PERIODS[1:]:
            entry[period] = replayed.summary(name, period).as_dict()
        controllers[name] = entry
    return {"controllers": controllers}


def replay_section(
    section: LogSection,
    backlash_dec_ms: float = 0.0,
    settings: ControlSettings | None = None,
    factor: int = 1,
) -> SectionReplay:
    """One section rebuilt and guided again by every controller (at ``factor`` times its
    cadence, `at_cadence`, when ``factor`` > 1: the log's own result then left out, as
    it was guided at its own cadence)."""
    open_loop = at_cadence(rebuild(section, backlash_dec_ms), factor)
    section = open_loop.section
    runs = {
        name: replay(name, open_loop, make(section)) for name, make in guiders(settings).items()
    }
    if factor == 1:
        runs["logged"] = logged(open_loop)
    runs["unguided"] = unguided(open_loop)
    return SectionReplay(open_loop, runs)


def replay_log(
    log: GuideLog,
    backlash_dec_ms: float = 0.0,
    settings: ControlSettings | None = None,
    factor: int = 1,
) -> NightReplay:
    """Every section of ``log`` with at least ``2 * factor`` frames, replayed (see the
    module; ``factor``: `replay_section`)."""
    sections = tuple(
        replay_section(s, backlash_dec_ms, settings, factor)
        for s in log.sections
        if s.frames >= 2 * factor
    )
    return NightReplay(log, sections)
