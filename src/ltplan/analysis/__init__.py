"""Numbers derived from run logs and experiment results, shared by experiments, plots and report.

This package sits below :mod:`ltplan.experiments` and :mod:`ltplan.plots`: it imports neither,
so a figure and a finding compute a metric from one definition.
"""
