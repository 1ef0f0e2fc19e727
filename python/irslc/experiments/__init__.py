"""Experiments that reproduce the paper's Figures 2–7 (``irslc reproduce``)."""

from irslc.experiments.reproduce import FIGURES, reproduce

__all__ = ["FIGURES", "reproduce"]
