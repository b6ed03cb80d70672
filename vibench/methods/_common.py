"""Shared pieces of the built-in methods: weights files, batch checks (input preparation is public
in :mod:`vibench.nn.inputs`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from vibench.api import Method, ModelContext
from vibench.errors import InputFileError, VibenchError
from vibench.nn.widths import check_width


class EncoderWidth:
    """A method whose encoders take option ``width`` (:mod:`vibench.nn.widths`): the value is
    checked when the method is created, before a run folder exists. Listed before ``Method``
    in the bases, so that its ``__init__`` runs ``Method``'s first."""

    opts: dict[str, Any]

    def __init__(self, task: str, options: dict[str, Any]) -> None:
        super().__init__(task, options)  # type: ignore[call-arg]  # Method's, next in the MRO
        check_width(self.opts["width"])


def built_context(method: Method) -> ModelContext:
    """``method.context``, which its ``build`` sets; an error where the model is not built yet."""
    if method.context is None:
        raise VibenchError(f"method {type(method).__name__}: its model is not built (no context)")
    return method.context


def load_state_dict_file(path: str | Path) -> dict[str, torch.Tensor]:
    """A local weights file, read with ``torch.load(weights_only=True)``; unwraps ``state_dict``
    and vibench checkpoints (``model``); a vibench run directory means its ``best.pt``."""
    path = Path(path)
    if path.is_dir() and (path / "checkpoints" / "best.pt").exists():
        path = path / "checkpoints" / "best.pt"
    if not path.exists():
        raise InputFileError(path, "no such weights file")
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:
        raise InputFileError(path, f"cannot be read as a torch weights file: {exc}") from None
    for key in ("state_dict", "model"):
        if isinstance(data, dict) and isinstance(data.get(key), dict):
            data = data[key]
    if not isinstance(data, dict) or not all(isinstance(v, torch.Tensor) for v in data.values()):
        raise InputFileError(path, "expected a state dict of tensors")
    return {k.removeprefix("module."): v for k, v in data.items()}


def load_into(
    module: torch.nn.Module,
    state: dict[str, Any],
    path: str | Path,
    what: str,
    skip_prefixes: tuple[str, ...] = (),
) -> int:
    """Copy matching tensors into ``module``; error when nothing or something mismatched fits."""
    own = module.state_dict()
    picked = {k: v for k, v in state.items() if not k.startswith(skip_prefixes)}
    missing = [k for k in own if k not in picked and not k.endswith("num_batches_tracked")]
    shape_bad = [k for k, v in picked.items() if k in own and own[k].shape != v.shape]
    if shape_bad:
        k = shape_bad[0]
        raise InputFileError(
            path,
            f"{what}: tensor '{k}' has shape {tuple(picked[k].shape)}, expected {tuple(own[k].shape)} "
            "(another architecture or `width`?)",
        )
    usable = {k: v for k, v in picked.items() if k in own}
    if not usable or missing:
        raise InputFileError(
            path,
            f"not a {what} state dict ({len(missing)} of {len(own)} tensors "
            f"missing, e.g. '{missing[0] if missing else '?'}')",
        )
    module.load_state_dict(usable, strict=False)
    return len(usable)


def require(batch: dict[str, Any], *keys: str) -> None:
    for k in keys:
        if k not in batch:
            raise VibenchError(f"batch lacks '{k}' (wrong sample kind for this method)")


def load_branch(
    module: torch.nn.Module,
    state: dict[str, torch.Tensor],
    path: str | Path,
    prefixes: tuple[str, ...],
    what: str,
    optional: bool = False,
) -> int:
    """Initialise ``module`` from the tensors of ``state`` (read from ``path`` by
    :func:`load_state_dict_file`) under the first of ``prefixes`` that has them all (e.g.
    ``net.trunk.`` of a PoseNet run, ``""`` for a bare state dict); ``optional``: return 0
    instead of raising when no prefix has them."""
    own = [k for k in module.state_dict() if not k.endswith("num_batches_tracked")]
    for prefix in prefixes:
        picked = {k[len(prefix) :]: v for k, v in state.items() if k.startswith(prefix)}
        if all(k in picked for k in own):
            return load_into(module, picked, path, what)
    if optional:
        return 0
    raise InputFileError(
        path, f"holds no {what} weights (looked for keys under {', '.join(repr(p) for p in prefixes)})"
    )
