"""Fault-tolerant control on the MuJoCo plant: the controller, the feedback, the closed loop.

:mod:`~testbed.control.law` the link-tracking law and the accommodation (docs/control.md,
eqs. C1-C5), :mod:`~testbed.control.feedback` what feeds back (nothing, the injected
faults, an estimator's one-step prediction), :mod:`~testbed.control.closed_loop` the
loop sample by sample, :mod:`~testbed.control.metrics` and
:mod:`~testbed.control.summary` the tracking and effort metrics and the summary's
``control`` section. The scenario's ``[control]`` section is
:class:`testbed.scenario.control.ControlConfig`.
"""
