"""The stacked-hourglass keypoint detector: ``keypoints: {name: hourglass}``.

Modules: :mod:`.network` (the network and the sub-pixel peak read-out), :mod:`.crop` (the crop
around the object mask), :mod:`.weights` (the model file), :mod:`.triangulate` (multi-view DLT
with outlier rejection), :mod:`.detector` (the :class:`~taskgrasp_core.protocols.
KeypointDetector`), :mod:`.datagen` and :mod:`.train` (training data and training). See
docs/keypoints.md.

Importing this package is cheap: torch and the weights load only when a detector is built.
"""

from __future__ import annotations

from typing import Any

from taskgrasp_core.hookspecs import hookimpl


def make_hourglass(**settings: Any) -> Any:
    """Factory of the ``hourglass`` detector (settings: the keys of conf/keypoints/hourglass.yaml
    other than ``name``)."""
    from taskgrasp_plugins.keypoints.hourglass.detector import HourglassDetector

    return HourglassDetector(**settings)


def _detector_class() -> type:
    from taskgrasp_plugins.keypoints.hourglass.detector import HourglassDetector

    return HourglassDetector


# The registry checks the settings against the detector's signature without importing torch.
make_hourglass.settings_of = _detector_class  # type: ignore[attr-defined]


@hookimpl
def taskgrasp_register_keypoint_detectors() -> dict[str, Any]:
    """The learned detector, as ``keypoints: {name: hourglass}``."""
    return {"hourglass": make_hourglass}
