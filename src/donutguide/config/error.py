"""`ConfigError`: the configuration file cannot be used, with every problem found."""

from __future__ import annotations

from donutguide.errors import DonutguideError

__all__ = ["ConfigError"]


class ConfigError(DonutguideError):
    """The configuration file cannot be used; one line per problem, each naming the file."""

    def __init__(self, source: str, problems: list[str]):
        self.source = source
        self.problems = list(problems)
        super().__init__("\n".join(f"{source}: {problem}" for problem in self.problems))
