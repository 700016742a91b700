"""Moved to :mod:`wcrl.reproduce.chapter4` (``python -m wcrl.reproduce table4``); this module re-exports it."""
from __future__ import annotations

from .reproduce.chapter4 import (  # noqa: F401
    COMBINED_GOALS, FIG_4_7_CLAIMS, TABLE_4_1, TABLE_4_2, TABLE_4_3, USERS, cell_path, counts, fmt, load_cell, plot_risk,
    table_4_1, table_4_2, table_4_3, table_risk,
)
