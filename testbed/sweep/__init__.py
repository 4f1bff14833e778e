"""Sweeps: many scenario variants from one file, run in parallel, tabulated and plotted.

:mod:`~testbed.sweep.spec` (the sweep file), :mod:`~testbed.sweep.run` (running it),
:mod:`~testbed.sweep.worker` (one member), :mod:`~testbed.sweep.executors` (local, Dask,
Ray), :mod:`~testbed.sweep.table` (the Parquet table), :mod:`~testbed.sweep.plots` and
:mod:`~testbed.sweep.report`.
"""
