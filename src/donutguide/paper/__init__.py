"""Reproductions of the tests of McCormac et al. (2013), one module per table or figure."""

from donutguide.paper.report import Section, write_report

__all__ = ["Section", "write_report"]
