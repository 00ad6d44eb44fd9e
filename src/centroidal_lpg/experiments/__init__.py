"""The paper's experiments (Sec. VI): scenario builders, the debris
generator and benchmark (Table II), time scores (Table I) and figures.

Command line: ``python -m centroidal_lpg.experiments table1|table2|figures|paper [--quick]``.
"""

from .debris import RANGES, DebrisTiming, debris_dict, debris_scenario, sample_offsets
from .debris_run import FORMULATIONS, DebrisConfig, run_debris, summarize

__all__ = ["RANGES", "DebrisTiming", "debris_dict", "debris_scenario", "sample_offsets", "FORMULATIONS",
           "DebrisConfig", "run_debris", "summarize"]
