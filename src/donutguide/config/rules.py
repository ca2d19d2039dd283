"""Rules that join keys: a backend and its address and device, the optics or a calibration.

Each function builds one table's dataclass from the values `read_tables` kept, appending a
problem for each rule broken. A rule is not checked when a key it depends on already failed,
so one mistake is reported once.
"""

from __future__ import annotations

from pathlib import Path

from donutguide.config.checks import kind, show
from donutguide.config.tables import (
    INDI_ADDRESS,
    INDI_DEVICE,
    CameraConfig,
    MeasureConfig,
    MountConfig,
)
from donutguide.errors import InputError
from donutguide.measure.options import MeasureOptions

__all__ = ["camera_table", "measure_table", "mount_table"]


def mount_table(given: dict, failed: set[str], problems: list[str]) -> MountConfig:
    """``[mount]``: indi and alpaca need an address; the device is a name or a number."""
    backend = given.get("backend", "indi")
    values = {"address": None, **given}
    if failed & {"mount", "mount.backend"}:
        return MountConfig(**values)
    if backend != "none" and given.get("address") is None and "mount.address" not in failed:
        told = "is missing" if "address" not in given else '= "" is empty'
        example = INDI_ADDRESS if backend == "indi" else "127.0.0.1:11111"
        problems.append(
            f"mount.address {told}; the {backend} backend needs host:port, e.g. {show(example)}"
        )
    address = given.get("address") or ""
    if backend == "alpaca" and address.startswith("unix:"):
        problems.append(
            f"mount.address = {show(address)}: the alpaca backend needs host:port (HTTP)"
        )
    device = given.get("device", 0 if backend == "alpaca" else INDI_DEVICE)
    if backend == "alpaca" and not isinstance(device, int):
        problems.append(
            f"mount.device = {show(device)} is {kind(device)}; "
            "the alpaca backend needs the device number, a whole number >= 0"
        )
    elif backend == "indi" and not isinstance(device, str):
        problems.append(
            f"mount.device = {show(device)} is {kind(device)}; "
            f"the indi backend needs the device name, e.g. {show(INDI_DEVICE)}"
        )
    return MountConfig(**{**values, "device": device})


def camera_table(given: dict, failed: set[str], problems: list[str], folder: Path) -> CameraConfig:
    """``[camera]``: the plate scale is needed unless a calibration file replaces the optics."""
    values = {"plate_scale": None, **given}
    if values.get("calibration") is not None:
        values["calibration"] = folder / values["calibration"]
    elif "plate_scale" not in given and not failed & {
        "camera",
        "camera.plate_scale",
        "camera.calibration",
    }:
        problems.append(
            "camera.plate_scale is missing; expected arcsec per unbinned pixel (a number > 0), "
            "or camera.calibration naming a calibration file"
        )
    return CameraConfig(**values)


def measure_table(given: dict, problems: list[str], folder: Path) -> MeasureConfig | None:
    """``[measure]``: the pixels to use, and `MeasureOptions` checked by its own rules too."""
    pixels = {name: given.pop(name) for name in ("mask", "region", "border") if name in given}
    if pixels.get("mask") is not None:
        pixels["mask"] = folder / pixels["mask"]
    max_shift = given.pop("max_shift", MeasureConfig.max_shift)
    try:
        options = MeasureOptions(**given, max_shift=max_shift)
    except InputError as error:  # MeasureOptions knows a rule the checks do not
        problems.append(f"measure: {error}")
        return None
    return MeasureConfig(**pixels, max_shift=max_shift, options=options)
