"""Lab records: scale M(t) → Q(t) → steady window → ⟨Q⟩, runs and campaigns.

See ``docs/lab.md`` for the file formats and the method.
"""

from .campaign import (
    REQUIRED_COLUMNS,
    TIDY_COLUMNS,
    Campaign,
    CampaignTable,
    GroupResult,
    read_campaign_table,
)
from .derivative import FlowRateSeries, despike, flow_rate, mass_resolution_kg
from .derived import mean_velocity, normalised_flow_rate, q_tilde_scale_kg_s
from .plateau import (
    PlateauOptions,
    SlopeFit,
    SteadyWindow,
    detect_steady_window,
    fit_steady_flow_rate,
    long_run_variance,
    require_resolved_flux,
)
from .records import ScaleRecord, read_scale_record, write_scale_record
from .runs import RunResult, RunSeries, analyse_run, process_record
from .synthetic import SyntheticTruth, synthetic_record
from .warnings import DataRepairWarning, LabWarning, MetadataWarning, NoPlateauWarning

__all__ = [
    "REQUIRED_COLUMNS",
    "TIDY_COLUMNS",
    "Campaign",
    "CampaignTable",
    "GroupResult",
    "read_campaign_table",
    "DataRepairWarning",
    "FlowRateSeries",
    "LabWarning",
    "MetadataWarning",
    "NoPlateauWarning",
    "PlateauOptions",
    "RunResult",
    "RunSeries",
    "ScaleRecord",
    "SlopeFit",
    "SteadyWindow",
    "SyntheticTruth",
    "analyse_run",
    "despike",
    "detect_steady_window",
    "fit_steady_flow_rate",
    "flow_rate",
    "long_run_variance",
    "mass_resolution_kg",
    "mean_velocity",
    "normalised_flow_rate",
    "process_record",
    "q_tilde_scale_kg_s",
    "read_scale_record",
    "require_resolved_flux",
    "synthetic_record",
    "write_scale_record",
]
