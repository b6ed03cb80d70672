"""Moved to :mod:`vibench.trajectory.sequence` (below the contracts, so :mod:`vibench.api` names it
without a circle); this name imports it for one more release, with a deprecation warning."""

import warnings

from vibench.trajectory.sequence import CameraStream, ImuStream, Sequence, SequenceWarning

__all__ = ["CameraStream", "ImuStream", "Sequence", "SequenceWarning"]

warnings.warn(
    "vibench.data.sequence is now vibench.trajectory.sequence; the old name goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)
