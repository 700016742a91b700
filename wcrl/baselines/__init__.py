"""Non-learned shared-control baselines of the thesis (Sec. 4.5.2, docs/thesis_notes.md §6).

- :class:`DLAFF`: the Dynamic Localized Adjustable Force Field (Eq. 4.16), on the sonars or the
  front LiDAR (Table 4.3, "APF-Sonar" / "APF-LiDAR"); :class:`DLAFFModule` wraps it for a
  TensorDict pipeline; :func:`build_dlaff` builds it from ``conf/baseline/dlaff_*.yaml``.
"""
from .dlaff import DLAFF, DLAFFConfig, DLAFFModule, QUADRANTS, build_dlaff

__all__ = ["DLAFF", "DLAFFConfig", "DLAFFModule", "QUADRANTS", "build_dlaff"]
