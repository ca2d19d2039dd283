"""Running every reproduction and writing the report."""

from __future__ import annotations

import time
from pathlib import Path

from donutguide.paper import fig1, fig10, limits, original, seeing, snr, table1, table2
from donutguide.paper.report import Section, write_report

__all__ = ["run_all"]


def run_all(out: Path, quick: bool, real: Path, progress=lambda name: None) -> list[Section]:
    """Run the tests in the paper's order; write ``out/report.md``; return the sections."""
    start = time.perf_counter()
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
    if original.available():
        peer = f"The original {original.LABEL} is measured on the same inputs, as star motion,"
    else:
        peer = f"Where the original would be measured: {original.MISSING}:"
    peer += (
        " in tests 2, 3, 4 and 6 of the seven below (Table 1, Table 2, the limiting SNR, "
        "Table 4); tests 1, 5 and 7 (a 1-D projection, a formula, a closed guide loop) have no "
        "place for it."
    )
    write_report(sections, out, quick, time.perf_counter() - start, peer)
    return sections
