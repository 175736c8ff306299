"""Pictures: plots of a run, animations, bench plots (the only package that imports matplotlib)."""
