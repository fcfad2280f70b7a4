"""Reproduction of the paper's figures and claims (``atc-sim paper``).

:func:`run_paper` runs every experiment (the 2-link arm of Figs. 2-5, a random
initial-condition sweep, panda and ur5), draws the figures and writes ``report.md`` and
``metrics.json``.
"""

from .pipeline import PaperOutputs, run_paper

__all__ = ["PaperOutputs", "run_paper"]
