"""The flexible joint robot as the observer sees it: parameters read from MJCF, the T-S model.

:mod:`~testbed.robot.elements` and :mod:`~testbed.robot.parameters` (reading a compiled
MuJoCo model), :mod:`~testbed.robot.ts_model` (the T-S descriptor matrices),
:mod:`~testbed.robot.premise` (the sector nonlinearity) and
:mod:`~testbed.robot.certificates` (the robot's mean-value vertices and certificates).
"""
