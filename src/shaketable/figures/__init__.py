"""Figures: the style every figure shares and the figures of one run."""
