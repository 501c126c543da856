"""Analysis layer: result tables with confidence intervals, the ablation report and the figures.

It reads logs and tables only; it runs nothing, so it imports no experiment code.
"""
