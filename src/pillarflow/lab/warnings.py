"""Named warnings of the lab pipeline.

Every repair the pipeline makes to a record (sorting time stamps, dropping NaN rows,
removing spikes, bridging a dropout, ...) is announced with a :class:`DataRepairWarning`;
a run that never reaches a steady plateau gives a :class:`NoPlateauWarning`; metadata that
disagree or are ignored give a :class:`MetadataWarning`. All derive from
:class:`~pillarflow.errors.PillarflowWarning`, so ``warnings.simplefilter("error",
PillarflowWarning)`` turns every one of them into an exception.
"""

from __future__ import annotations

import warnings as _warnings

from ..errors import PillarflowWarning


class LabWarning(PillarflowWarning):
    """Base class of the warnings of :mod:`pillarflow.lab`."""


class DataRepairWarning(LabWarning):
    """A record was repaired (rows dropped or averaged, times sorted, spikes removed)."""


class NoPlateauWarning(LabWarning):
    """A run has no steady window (no flow, too short, or a drifting flow rate)."""


class MetadataWarning(LabWarning):
    """Metadata were ignored, overridden or are inconsistent."""


def warn(category: type[LabWarning], message: str, sink: list[str] | None = None) -> None:
    """Issue ``message`` as ``category`` and append it to ``sink`` (a result's warnings)."""
    if sink is not None:
        sink.append(f"{category.__name__}: {message}")
    _warnings.warn(message, category, stacklevel=3)
