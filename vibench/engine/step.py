"""One training step as ``vibench train`` takes it, and the settings that decide its speed.

``benchmarks/bench_throughput.py`` times :func:`train_step` itself, so the measured rate is the
rate of the engine's loop. What is fixed here and what is a setting:

- Layout (``prepare_model`` / ``to_device``): image batches and convolution weights in
  ``channels_last`` when ``memory_format`` says so (``--set memory_format=channels_last``); the
  values are the same, only the strides change.
- Mixed precision (``--set amp=true``): bf16 autocast of the training step on CUDA, and on CPUs
  with native bf16 (AVX512-BF16 or AMX; :func:`check_amp` refuses others). It changes the numbers,
  so it is off unless asked for. Validation and prediction stay float32: poses regressed in bf16
  keep 8 bits of mantissa (centimetres at a few metres).
- Images on the device (:func:`images_on_device`): on an accelerator the loader sends uint8
  pixels and :func:`prepare_batch` normalises the whole batch there
  (:mod:`vibench.samples.device_images`: the same float32 numbers, a quarter of the bytes, and
  no float conversion on the loader's workers); on the CPU the workers normalise, as before.
"""

from __future__ import annotations

from contextlib import AbstractContextManager
from typing import Any

import torch

from vibench.engine.batches import to_device
from vibench.errors import VibenchError

MEMORY_FORMATS = ("contiguous", "channels_last")
#: The layout ``vibench train`` and ``vibench predict`` use (measured: benchmarks/README.md,
#: "Training throughput").
MEMORY_FORMAT = "contiguous"


def cpu_has_bf16() -> bool:
    """Whether oneDNN runs bf16 natively on this CPU (AVX512-BF16 or AMX)."""
    if not torch.backends.mkldnn.is_available():
        return False
    try:
        return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):
        return False


def check_amp(amp: bool, device: torch.device) -> bool:
    """Whether the training step runs under bf16 autocast on ``device``; refuses a CPU without
    native bf16 (emulated bf16 is slower than float32 there, and changes the numbers)."""
    if not amp:
        return False
    if device.type == "cpu" and not cpu_has_bf16():
        raise VibenchError(
            "option `amp=true`: this CPU has no native bf16 (AVX512-BF16 or AMX), "
            "where bf16 autocast is slower than float32; leave amp off"
        )
    return True


def autocast(device: torch.device, amp: bool) -> AbstractContextManager[Any]:
    """bf16 autocast on ``device`` when ``amp`` (see :func:`check_amp`), else nothing."""
    return torch.autocast(device.type, dtype=torch.bfloat16, enabled=amp)


def channels_last(memory_format: str) -> bool:
    if memory_format not in MEMORY_FORMATS:
        from vibench.errors import UnknownNameError

        raise UnknownNameError("memory_format", str(memory_format), MEMORY_FORMATS)
    return memory_format == "channels_last"


def prepare_model(
    model: torch.nn.Module, device: torch.device, memory_format: str = "contiguous"
) -> torch.nn.Module:
    """``model`` on ``device``; 4-D weights (convolutions) in channels_last when asked."""
    model = model.to(device)
    if channels_last(memory_format):
        # Module.to(memory_format=...) is a documented call form that torch's overloads omit
        model = model.to(memory_format=torch.channels_last)  # type: ignore[call-overload]
    return model


def images_on_device(device: torch.device) -> bool:
    """Whether the loaders of a run on ``device`` deliver uint8 images for :func:`prepare_batch`
    to normalise there: on an accelerator, where it is free and a quarter of the bytes travel."""
    return device.type != "cpu"


def prepare_batch(
    batch: dict[str, Any], device: torch.device, memory_format: str = "contiguous"
) -> dict[str, Any]:
    """``batch`` on ``device``, its uint8 images (a loader of :func:`images_on_device`)
    normalised there; 4-D float tensors (image batches) in channels_last when asked."""
    from vibench.samples.device_images import normalize_batch

    batch = normalize_batch(to_device(batch, device))
    if not channels_last(memory_format):
        return batch
    return {
        k: v.contiguous(memory_format=torch.channels_last)
        if isinstance(v, torch.Tensor) and v.dim() == 4 and v.is_floating_point()
        else v
        for k, v in batch.items()
    }


def train_step(
    method: Any,
    model: torch.nn.Module,
    batch: dict[str, Any],
    optimizer: Any,
    device: torch.device,
    *,
    amp: bool = False,
    memory_format: str = "contiguous",
) -> dict[str, float]:
    """The engine's step: the batch to the device, the method's ``training_step`` (under
    autocast when ``amp``). Returns the method's logs (``loss`` first)."""
    batch = prepare_batch(batch, device, memory_format)
    with autocast(device, amp):
        return method.training_step(model, batch, optimizer)


class shared_forward:  # noqa: N801 - used as a context manager, like torch.inference_mode
    """Within the block, a call of ``model`` with the very same argument objects as its previous
    call returns the previous output instead of running the network again.

    Validation asks the method for its predictions (``predict``) and for its loss (``loss``) on
    each batch; both run the model on the batch's tensors, so without this every validation batch
    costs two forward passes. Only the top-level module's ``forward`` is cached, keyed by the
    identity of its arguments (the cached arguments are held, so their memory cannot be reused by
    other tensors while cached); a call with any other argument runs the model as usual. Use it
    only where the forward is a pure function of its inputs: eval mode (no dropout, no batch-norm
    updates) and no gradients -- :func:`~vibench.engine.train.validate` enters it inside
    ``torch.inference_mode`` with the model in eval mode. Submodules (e.g. the Monte-Carlo
    dropout passes of ``bnn``) are never cached.
    """

    def __init__(self, model: torch.nn.Module) -> None:
        self.model = model
        self.hits = 0
        self._key: tuple[Any, ...] | None = None
        self._out: Any = None

    def __enter__(self) -> shared_forward:
        original = self.model.forward

        def forward(*args: Any, **kwargs: Any) -> Any:
            if self._key is not None and _same_call(self._key, args, kwargs):
                self.hits += 1
                return _fresh(self._out)
            out = original(*args, **kwargs)
            self._key, self._out = (args, kwargs), out
            return _fresh(out)

        self.model.forward = forward
        return self

    def __exit__(self, *exc: Any) -> None:
        del self.model.forward  # the class's forward again
        self._key = self._out = None


def _same_call(
    key: tuple[tuple[Any, ...], dict[str, Any]], args: tuple[Any, ...], kwargs: dict[str, Any]
) -> bool:
    """The same argument objects (``is``), positionally and by keyword."""
    old_args, old_kwargs = key
    return (
        len(args) == len(old_args)
        and all(a is b for a, b in zip(args, old_args, strict=False))
        and kwargs.keys() == old_kwargs.keys()
        and all(kwargs[k] is old_kwargs[k] for k in kwargs)
    )


def _fresh(out: Any) -> Any:
    """A new container of the same outputs (a caller that adds or replaces keys of the dict it
    got does not change what the next caller gets; the tensors are shared)."""
    if isinstance(out, dict):
        return {k: _fresh(v) for k, v in out.items()}
    if isinstance(out, (list, tuple)) and not hasattr(out, "_fields"):
        return type(out)(_fresh(v) for v in out)
    return out
