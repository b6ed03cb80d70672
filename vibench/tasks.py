"""The tasks a method can learn, as plain data below every room: absolute pose regression
(``apr``: the pose of each frame) and relative pose regression (``rpr``: the motion between
consecutive frames, i.e. odometry). The contracts (:mod:`vibench.api`) and the dataset registry
(:mod:`vibench.data.registry`) both name them, so they live in neither."""

TASKS = ("apr", "rpr")
