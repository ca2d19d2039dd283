"""`template`: a commented ``observatory.toml`` with every key at its default.

Each key is written under a comment saying what it is and what is allowed; a key whose
default is None is written commented out, with an example.
(The module is not named ``template`` so that ``donutguide.config.template`` stays the
function.)
"""

from __future__ import annotations

from donutguide.config.checks import OMIT, show
from donutguide.config.schema import schema

__all__ = ["template"]

_HEADER = """\
# observatory.toml: how donutguide drives this observatory's mount and reads its camera.
# Every key may be left out (it then takes the value shown here), except mount.address for
# the indi and alpaca backends and camera.plate_scale unless camera.calibration is given.
# Relative paths are relative to this file's folder. Check it with: donutguide config check
"""


def template() -> str:
    """A commented ``observatory.toml`` with every key at its default."""
    lines = [_HEADER.rstrip("\n")]
    for table, keys in schema().items():
        lines += ["", f"[{table}]"]
        for name, key in keys.items():
            lines.append(f"# {key.what}: {key.expected}")
            if key.default is OMIT:
                lines.append(f"# {name} = {key.example}")
            else:
                lines.append(f"{name} = {show(key.default)}")
    return "\n".join(lines) + "\n"
