"""Sweeps: experiments x partners x scenario variants, in parallel on Ray.

``wbc sweep SWEEP.yaml --out DIR`` (docs/sweep.md): the sweep's schema is
:mod:`wbc.config.sweep`, the Ray driver :mod:`wbc.sweep.runner`, the tasks it
runs :mod:`wbc.sweep.tasks`, the rows it streams :mod:`wbc.sweep.results`, the
page it writes :mod:`wbc.sweep.report`.
"""
