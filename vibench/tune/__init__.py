"""``vibench tune``: Optuna studies over a method's declared search space, on validation only.

- :mod:`vibench.tune.space` -- search spaces (method declarations, ``--space`` files).
- :mod:`vibench.tune.preset` -- the ``best.yaml`` preset a study writes and ``--set @FILE`` reads.
- :mod:`vibench.tune.study` -- studies, trials as run folders, workers.
- :mod:`vibench.tune.storage` -- Optuna's RDB storage of a study (sqlite or a server).
- :mod:`vibench.tune.ray_trials` -- ``--executor ray``: each trial a Ray task on the storage.
- :mod:`vibench.tune.report` -- ``vibench tune show``: best trials, importances, history.

Optuna is an optional extra (``pip install "vibench[tune]"``), imported only by the study, its
storage, Ray trials and the report; Ray (``pip install "vibench[ray]"``) only by ``ray_trials``,
through the bench's executor.
"""
