"""Configuration: robot parameters, pose-shape tasks, task suites and the shipped TOML files."""
