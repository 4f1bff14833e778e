"""MuJoCo-in-the-loop testbed: plant, faults, sampling, closed loop, metrics, logging, CLI."""
