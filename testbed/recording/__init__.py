"""The Rerun recording of a run: the log (:mod:`~testbed.recording.log`), its layout
(:mod:`~testbed.recording.blueprint`), its styles, the robot's geometry and the metadata
tables."""
