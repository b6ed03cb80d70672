"""Splits generated from a dataset's sequences (``cross_validation`` in ``datasets.yaml``), so
that every sequence is tested by a model that never trained on it -- written as data, never
typed split by split::

    cross_validation:
      rpr: [leave-one-out, swap default]

- ``leave-one-out``: one split per sequence, ``loo-<sequence>``: test that sequence, train on all
  the others (validation carved from each, as for any split without ``val``);
- ``swap <split>``: ``<split>-swapped``, the named split with train and test exchanged (two folds
  with the named split: every sequence of either side tested once).

Generated splits join the typed ones (``vibench datasets NAME`` lists them); a generated name
that a typed split already has is an error.
"""

from __future__ import annotations

from typing import Any

from vibench.data.splits import Split
from vibench.errors import InputFileError

GENERATORS = ("leave-one-out", "swap <split>")


def generate_splits(
    task: str,
    spec: Any,
    sequences: list[str],
    typed: dict[str, Split],
    fraction: float,
    origin: str,
    where: str,
) -> dict[str, Split]:
    """The splits that ``spec`` (a list of generators) makes for ``task``."""
    if isinstance(spec, str):
        spec = [spec]
    if not isinstance(spec, list) or not spec or not all(isinstance(s, str) for s in spec):
        raise InputFileError(origin, f"{where}: expected a list of generators ({', '.join(GENERATORS)})")
    out: dict[str, Split] = {}
    for item in spec:
        kind, _, arg = item.strip().partition(" ")
        if kind == "leave-one-out" and not arg:
            if len(sequences) < 2:
                raise InputFileError(origin, f"{where}: leave-one-out needs two sequences or more")
            for seq in sequences:
                others = tuple(s for s in sequences if s != seq)
                out[f"loo-{seq}"] = Split(f"loo-{seq}", task, others, (seq,), (), fraction)
        elif kind == "swap" and arg.strip():
            base = typed.get(arg.strip())
            if base is None:
                raise InputFileError(
                    origin,
                    f"{where}: swap names split '{arg.strip()}', which {task} does not have "
                    f"(it has: {', '.join(typed) or 'none'})",
                )
            if base.val:
                raise InputFileError(origin, f"{where}: swap of '{base.name}', which names val sequences")
            name = f"{base.name}-swapped"
            out[name] = Split(name, task, base.test, base.train, (), base.val_fraction)
        else:
            raise InputFileError(
                origin, f"{where}: unknown generator '{item}' (known: {', '.join(GENERATORS)})"
            )
    clash = sorted(set(out) & set(typed))
    if clash:
        raise InputFileError(origin, f"{where}: generated split '{clash[0]}' is also a typed split")
    return out
