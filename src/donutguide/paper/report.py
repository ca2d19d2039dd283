"""The shared report writer: one section per test, the paper's numbers beside ours."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Section", "write_report"]


@dataclass
class Section:
    """One test: what was done, the comparison table, the figure, and the checks."""

    title: str
    method: str
    header: tuple[str, ...]
    rows: list[tuple] = field(default_factory=list)
    figure: str = ""
    notes: list[str] = field(default_factory=list)
    checks: dict[str, bool] = field(default_factory=dict)

    def markdown(self) -> str:
        lines = [f"## {self.title}", "", self.method, ""]
        lines.append("| " + " | ".join(self.header) + " |")
        lines.append("|" + "---|" * len(self.header))
        for row in self.rows:
            lines.append("| " + " | ".join(_cell(v) for v in row) + " |")
        lines.append("")
        if self.figure:
            lines += [f"![{self.title}]({self.figure})", ""]
        lines += [f"- {note}" for note in self.notes]
        if self.checks:
            lines.append(
                "- checks: "
                + ", ".join(
                    f"{name} {'passed' if ok else 'FAILED'}" for name, ok in self.checks.items()
                )
            )
        return "\n".join(lines) + "\n"


def _cell(value) -> str:
    if isinstance(value, float):
        return f"{value:.3f}" if abs(value) < 1000 else f"{value:.0f}"
    return str(value)


def write_report(
    sections: list[Section],
    out: Path,
    quick: bool,
    seconds: float | None = None,
    peer: str = "",
) -> Path:
    """Write ``out/report.md`` from the sections (figures are already in ``out``).

    ``seconds`` is the run's wall time; ``peer`` a line on the original donuts column.
    """
    out.mkdir(parents=True, exist_ok=True)
    mode = "quick (reduced trial counts)" if quick else "full"
    took = f", {seconds:.0f} s wall time" if seconds is not None else ""
    text = [
        "# DONUTS (McCormac et al. 2013) reproduced with donutguide",
        "",
        f"Run: {mode}{took}. Each section gives the paper's figure and ours side by side.",
        "",
    ]
    if peer:
        text += [peer, ""]
    text += [section.markdown() for section in sections]
    path = out / "report.md"
    path.write_text("\n".join(text))
    return path
