"""Training samples: torch ``Dataset``s of the paper's sample types over vibench sequences.

Frames. Samples index the *frame clock* of a sequence (:func:`frame_clock`): the camera frames
inside the ground-truth span (``Sequence.frame_index``, poses ``Sequence.frame_poses``), or, for a
sequence without camera (inertial-only), a virtual clock at ``virtual_rate_hz`` (default 20 Hz)
from the first ground-truth stamp, with ground-truth poses interpolated at its ticks. Frame ``k``
below is an index into that clock; ``index`` in a sample holds it, ``t_ns`` its stamps.

Sample types (``kind`` in :func:`make_dataset`), each item a dict of tensors. ``S`` = ``steps``,
``W`` = ``window`` (200), ``C, H, W_img`` = channels and image size:

=========== ============== ====================== ===========================================
kind        key            shape                  meaning
=========== ============== ====================== ===========================================
``apr``     ``image``      (C, H, W_img)          ``steps=None``: one frame ``k``
            ``p``, ``q``   (3,), (4,)             absolute pose of frame ``k``
            ``images``     (S, C, H, W_img)       ``steps=S``: frames :func:`tuple_indices`
            ``p``, ``q``   (S, 3), (S, 4)         (MapNet: gap ``gap``, centred on ``k``)
``rpr_v``   ``images``     (2, C, H, W_img)       frames ``(i, i+1)``
            ``dp``, ``dq`` (3,), (4,)             relative pose from ``i`` to ``i+1``
            ``gyro`` ...   as ``rpr_i``           only with ``with_imu=True`` (RPR-RPR fusion)
``rpr_i``   ``gyro``       (W, 3)                 IMU window of the interval ``(i, i+1)``
            ``accel``      (W, 3)
            ``imu_valid``  (W,) bool              False where the window was padded
            ``dp``, ``dq`` (3,), (4,)             relative pose from ``i`` to ``i+1``
            ``gyro_dq``    (4,)                   only with ``gyro_rotation=True``: the raw
                                                  gyroscope integrated from ``t_i`` to
                                                  ``t_{i+1}`` (:mod:`vibench.inertial`)
            ``gyro_dq_jac`` (3, 3)                with it: that rotation's Jacobian in a
                                                  constant gyroscope bias
``fusion``  ``images``     (S, C, H, W_img)       frames :func:`tuple_indices` (``S >= 2``)
            ``p``, ``q``   (S, 3), (S, 4)         absolute poses of the S frames
            ``dp``, ``dq`` (S-1, 3), (S-1, 4)     relative poses between consecutive frames
            ``gyro`` ...   (S-1, W, 3)            the window of each consecutive interval;
                                                  ``imu_per_frame=True``: (S, W, 3), the window
                                                  of each frame (the interval ``(k, k)``;
                                                  APR_V-RPR_I fusion)
            ``gyro_dq`` ... (S-1, 4), (S-1, 3, 3)  only with ``gyro_rotation=True``: as
                                                  ``rpr_i``, per interval (``imu_per_frame``:
                                                  (S, ...), the interval ending at each frame,
                                                  the first the identity)
all         ``index``      () or (S,) int64       frame-clock indices of the frames used
            ``t_ns``       () or (S,) int64       their stamps (ns)
=========== ============== ====================== ===========================================

Labels are float32: positions in metres (world frame; :class:`NormStats` has the training
position mean/std for methods that normalise), quaternions xyzw with ``w >= 0``; relative poses
from frame a to b in frame a, ``dp = R_a^T (p_b - p_a)``, ``dq = q_a^-1 q_b`` (geometry.relative).

Images: uint8 from the image store (:mod:`vibench.samples.cache`), optionally corrupted
(:mod:`vibench.samples.corruptions`, keyed by the camera row), then ``(x / 255 - mean) / std`` per
channel with the training-split :class:`NormStats`, as float32 ``C x H x W``.

IMU windows (IMUNet's 200 samples, separate gyro and accelerometer branches; raw sensor-frame
values, normalised with the training gyro/accel mean and std). ``imu_window`` (sample option, and
``--set imu_window=...`` of the methods that take IMU windows) places the window of the interval
from frame a to frame b, with ``last(t)`` the last IMU sample whose stamp is ``<= t``
(``searchsorted(t_imu, t, "right") - 1``):

- ``centred`` (default, the paper's "past and future IMU readings" and the IMUNet reference
  implementation, ``jpsml/6-DOF-Inertial-Odometry`` ``load_dataset_6d_quat``: samples
  ``idx+1 .. idx+200`` around the label pair ``idx+95, idx+105``): with ``c = last(m)`` at the
  interval's midpoint ``m = t_a + (t_b - t_a) // 2``, samples ``c - (W - 1) // 2`` onwards (``W``
  samples), so the interval sits in the middle and the window reads about ``W / 2`` samples
  (0.5 s at 200 Hz) beyond ``t_b`` -- an offline set-up;
- ``causal`` (online use): the window *ends at b's stamp*, samples ``last(t_b) - W + 1 ..
  last(t_b)``.

Samples are in time order. Every IMU sample of the stream is used, also those outside the
ground-truth span. Indices before the stream's start are clamped to 0 (sample 0 repeated), those
after its end to the last sample, and ``imu_valid`` is False for them.

Tuples (``apr`` with ``steps``, ``fusion``): MapNet's ``MF.get_indices``, offsets
``0, gap, 2 gap, ...`` re-centred on the middle (``offsets -= offsets[S // 2]``), added to ``k``
and clamped to the dataset's frame range, so ends repeat frames (a repeated pair has identity
relative pose) and the dataset has one sample per frame. Pairs (``rpr_v``, ``rpr_i``) are
``(i, i+1)`` with both frames in the range: ``len = frames - 1``.

Validation: :func:`split_validation` carves the last ``fraction`` (10 %) of each training
sequence's frames, contiguous in time; since tuples and pairs stay inside their range, no training
sample uses a validation frame or label. IMU *inputs* cross the boundary: a window of the first
validation intervals reads samples of the training span, and with ``centred`` windows the last
training intervals read up to ``W / 2`` samples (0.5 s) of the validation span.
"""

from __future__ import annotations

from vibench.samples.building import (
    SAMPLE_TYPES,
    TrainingSamples,
    concat,
    load_data,
    make_dataset,
    sample_type,
    sequence_datasets,
    training_datasets,
)
from vibench.samples.clock import (
    FrameClock,
    check_imu_window,
    frame_clock,
    imu_window_starts,
    tuple_indices,
    virtual_stamps,
    window_ends,
    window_indices,
)
from vibench.samples.constants import (
    DEFAULT_IMU_WINDOW,
    IMU_WINDOW,
    IMU_WINDOWS,
    STD_FLOOR,
    VAL_FRACTION,
    VIRTUAL_RATE_HZ,
    Sample,
)
from vibench.samples.datasets import (
    AprSamples,
    FusionSamples,
    RprInertialSamples,
    RprVisualSamples,
    SampleDataset,
)
from vibench.samples.normalization import (
    Moments,
    NormStats,
    compute_stats,
    normalize_image,
)
from vibench.samples.sequence_data import (
    ImageOptions,
    SequenceData,
)
from vibench.samples.validation import (
    SplitRanges,
    carve_validation,
    split_validation,
)

__all__ = [
    "AprSamples",
    "DEFAULT_IMU_WINDOW",
    "FrameClock",
    "FusionSamples",
    "IMU_WINDOW",
    "IMU_WINDOWS",
    "ImageOptions",
    "Moments",
    "NormStats",
    "RprInertialSamples",
    "RprVisualSamples",
    "SAMPLE_TYPES",
    "STD_FLOOR",
    "Sample",
    "SampleDataset",
    "SequenceData",
    "SplitRanges",
    "TrainingSamples",
    "VAL_FRACTION",
    "VIRTUAL_RATE_HZ",
    "carve_validation",
    "check_imu_window",
    "compute_stats",
    "concat",
    "frame_clock",
    "load_data",
    "make_dataset",
    "normalize_image",
    "sample_type",
    "sequence_datasets",
    "split_validation",
    "training_datasets",
    "tuple_indices",
    "virtual_stamps",
    "window_ends",
    "window_indices",
    "imu_window_starts",
]
