"""Running every reproduction and writing the report."""

from __future__ import annotations

from pathlib import Path

from donutguide.paper import fig1, fig10, limits, seeing, snr, table1, table2
from donutguide.paper.report import Section, write_report

__all__ = ["run_all"]


def run_all(out: Path, quick: bool, real: Path, progress=lambda name: None) -> list[Section]:
    """Run the tests in the paper's order; write ``out/report.md``; return the sections."""
    out.mkdir(parents=True, exist_ok=True)
    steps = (
        ("Fig. 1", lambda: fig1.run(out, quick)),
        ("Table 1", lambda: table1.run(out, quick, real)),
        ("Table 2", lambda: table2.run(out, quick, real)),
        ("limiting SNR", lambda: snr.run(out, quick)),
        ("Table 3 / Fig. 9", lambda: limits.run(out, quick)),
        ("Table 4", lambda: seeing.run(out, quick, real)),
        ("Fig. 10", lambda: fig10.run(out, quick)),
    )
    sections = []
    for name, step in steps:
        progress(name)
        sections.append(step())
    write_report(sections, out, quick)
    return sections
