"""Analysis of runs: lower bounds on task time, loop margins of the thermal control, sweeps."""
