"""Estimators: from the plant's measurements to the state a controller acts on.

Each implements :class:`~twosr_mpc.loop.interfaces.Estimator`. :class:`StateFeedback` hands the
measurement on unchanged (do-mpc's ``StateFeedback``); it is the loop's default.
"""

from twosr_mpc.estimators.feedback import StateFeedback

__all__ = ["StateFeedback"]
