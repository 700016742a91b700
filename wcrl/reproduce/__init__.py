"""The thesis's tables, regenerated from evaluations: ``python -m wcrl.reproduce <table>`` (see
:mod:`wcrl.reproduce.__main__` for the commands).

* :mod:`.chapter3`: Tables 3.4 and 3.5 (reference numbers ``TABLE_3_4``, ``TABLE_3_5``; builders
  :func:`table_3_4`, :func:`table_3_5`);
* :mod:`.hall`: the empty-hall goal-reaching check (``wcrl/worlds/empty_hall.yaml``);
* :mod:`.chapter4`: Tables 4.1-4.3, Fig. 4.7 and the Fig. 4.3 sweep (shared control);
* :mod:`.chapter5`: Sec. 5.5, head control in simulation;
* :mod:`.runs`: ``--from``: training runs under a folder, grouped by variant, one seed chosen on
  the training world;
* :mod:`.stats`: the 95 % Wilson score interval of every rate (:func:`wilson`).
"""
from __future__ import annotations

from .chapter3 import NOT_IMPLEMENTED, TABLE_3_4, TABLE_3_5, UNSEEN_NAMES, VARIANTS, fmt, table_3_4, table_3_5
from .common import ROOT, attach_counts, eval_config, goal_counts, load_manifest
from .stats import rate_ci, wilson

__all__ = ["NOT_IMPLEMENTED", "ROOT", "TABLE_3_4", "TABLE_3_5", "UNSEEN_NAMES", "VARIANTS", "attach_counts", "eval_config",
           "fmt", "goal_counts", "load_manifest", "rate_ci", "table_3_4", "table_3_5", "wilson"]
