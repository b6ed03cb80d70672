"""Figures from files vibench wrote (records, run folders, predictions), never from re-running models.

matplotlib is imported here and nowhere else in vibench (Agg backend, no display needed); only the
``vibench plot`` and ``vibench report`` commands import this package, inside their bodies.

=====================  ===================================================================
:mod:`.style`          colours, line styles, the ``paper`` style, saving PNG/PDF/SVG
:mod:`.inputs`         estimates, run folders, metrics.csv, variances, gates, corruptions
:mod:`.trajectories`   ``plot traj`` and ``plot error``
:mod:`.results`        ``plot box`` and ``plot robustness`` (from result records)
:mod:`.training`       ``plot curves`` (metrics.csv)
:mod:`.uncertainty`    ``plot uncertainty`` (bnn runs)
:mod:`.gates`          ``plot gates`` (``vibench predict --record-gates``)
:mod:`.report`         ``vibench report``: one self-contained HTML page
=====================  ===================================================================
"""
