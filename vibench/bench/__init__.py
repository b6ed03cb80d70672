"""``vibench bench``: experiment files -> runs with dependencies -> executors -> status.

- :mod:`.experiment` reads and validates an experiment file (YAML).
- :mod:`.plan` expands it into runs: one per (method, task, dataset, split, seed), each with the
  runs it depends on (a fusion method starts from its baselines' trained runs) and the hash of its
  resolved configuration, which names its folder (:mod:`vibench.identity`).
- :mod:`.state` reads and writes what a run's folder says about it (done, failed, running).
- :mod:`.executors` runs each run in a child process (:mod:`.child`), locally or as a Ray task.
- :mod:`.runner` orders the runs, isolates failures and reports progress (:mod:`.progress`).

Run folders are named by the identity of their configuration (:mod:`vibench.identity`).
"""
