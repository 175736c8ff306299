"""The closed loop: the interfaces between controller, plant and estimator, the simulator,
the result schema and the progress watchdog."""
