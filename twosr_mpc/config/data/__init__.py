"""Robot and task files shipped with twosr_mpc (``models/`` at the top of the repository links
here)."""
