"""``vibench plugins new NAME``: a working method-plugin package to start from.

The skeleton is a real plugin: ``pip install`` makes vibench discover it, and its method (a small
MLP regressing relative poses from the 200-sample IMU window, vibench's heads and losses) trains,
predicts and passes ``vibench.testing.check_method`` as generated. Layout::

    NAME/
      pyproject.toml               entry point [project.entry-points.vibench]; setuptools>=70.1
      README.md  CHANGELOG.md  .gitignore
      src/MODULE/__init__.py       the hook implementation only (cheap: no torch import)
      src/MODULE/method.py         the Method subclass (imports torch)
      tests/test_MODULE.py         discovery + vibench.testing.check_method

``MODULE`` is NAME with dashes as underscores; the method is NAME without a ``vibench-`` prefix.
Kept free of numpy and torch: the templates are plain strings.
"""

from __future__ import annotations

import keyword
import re
from dataclasses import dataclass
from pathlib import Path

from vibench.errors import VibenchError

_NAME = re.compile(r"^[a-z][a-z0-9_]*(-[a-z0-9_]+)*$")


@dataclass(frozen=True)
class PluginNames:
    distribution: str  # vibench-demo
    module: str  # vibench_demo
    method: str  # demo
    cls: str  # Demo

    @classmethod
    def of(cls, name: str) -> PluginNames:
        """Validate ``name`` and derive the module, method and class names from it."""
        if not _NAME.match(name or ""):
            raise VibenchError(
                f"invalid plugin name {name!r}: use lower-case letters, digits, '_' and '-', "
                "starting with a letter (e.g. vibench-mymethod)"
            )
        module = name.replace("-", "_")
        method = re.sub(r"^vibench[-_]", "", name)
        if module == "vibench" or not method:
            raise VibenchError(
                f"invalid plugin name {name!r}: it would shadow vibench itself (e.g. vibench-mymethod)"
            )
        if not module.isidentifier() or keyword.iskeyword(module):
            raise VibenchError(f"invalid plugin name {name!r}: '{module}' is not a Python module name")
        words = [w for w in re.split(r"[-_]", method) if w]
        cls_name = "".join(w[:1].upper() + w[1:] for w in words) or "Method"
        if cls_name[0].isdigit():
            cls_name = "M" + cls_name
        return cls(name, module, method, cls_name)


PYPROJECT = """\
[build-system]
# setuptools >= 70.1 builds wheels without the `wheel` package (older ones fail an offline
# `pip install --no-build-isolation` with "invalid command 'bdist_wheel'").
requires = ["setuptools>=70.1"]
build-backend = "setuptools.build_meta"

[project]
name = "{distribution}"
version = "0.1.0"
description = "A vibench method plugin: {method}."
readme = "README.md"
requires-python = ">=3.10"
dependencies = ["vibench>={vibench_floor},<{vibench_ceiling}", "torch>=2.4"]

[project.entry-points.vibench]
# A unique entry-point name, derived from the distribution (pluggy skips a reused one).
{module} = "{module}"

[tool.setuptools.packages.find]
where = ["src"]

[tool.pytest.ini_options]
testpaths = ["tests"]
"""

INIT = '''\
"""{distribution}: registers the vibench method `{method}`.

Only the hook implementation lives here: vibench imports this module to list plugins, so it stays
cheap. The target string is imported (with torch) only when `{method}` is used.
"""

from __future__ import annotations

from typing import Any

from vibench import hookimpl

__version__ = "0.1.0"


@hookimpl
def register_methods(register: Any) -> None:
    register("{method}", "{module}.method:{cls}", tasks=("rpr",), inputs=("imu",),
             summary="RPR_I: an MLP on the 200-sample IMU window, relative pose between frames")
'''

METHOD = '''\
"""`{method}`: relative pose between consecutive frames from the IMU window (an MLP).

Replace the network and keep the contract (vibench.api.Method): ``sample_spec`` names the samples
(see vibench.samples: ``rpr_i`` gives ``gyro``/``accel`` (B, 200, 3) and labels ``dp``/``dq``),
``build`` returns the torch module, ``loss`` a scalar and values to log, ``predict`` metric-unit
outputs (``dp`` (B, 3) in metres, ``dq`` (B, 4) unit quaternions xyzw).
"""

from __future__ import annotations

from typing import Any

import torch
from torch import nn

from vibench.api import Method, ModelContext, SampleSpec
from vibench.samples import IMU_WINDOW
from vibench.nn.heads import PoseHead, identity_bias_
from vibench.nn.losses import HomoscedasticLoss, normalize_quat, quaternion_multiplicative_error


class {cls}Net(nn.Module):
    """(B, W, 3) gyro and accel -> flatten -> 2 x (FC, ReLU) -> dp (3), dq (4, starts at identity)."""

    def __init__(self, window: int = IMU_WINDOW, hidden: int = 256, dropout: float = 0.1) -> None:
        super().__init__()
        self.mlp = nn.Sequential(nn.Flatten(), nn.Linear(window * 6, hidden), nn.ReLU(),
                                 nn.Dropout(dropout), nn.Linear(hidden, hidden), nn.ReLU())
        self.head = identity_bias_(PoseHead(hidden, None))
        self.criterion = HomoscedasticLoss(0.0, 0.0)  # learned loss weights, saved with the model

    def forward(self, gyro: torch.Tensor, accel: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.head(self.mlp(torch.cat([gyro, accel], dim=-1)))


class {cls}(Method):
    """RPR_I with an MLP (IMUNet's loss: L1 on dp, QME on dq, learned weighting)."""

    #: its tasks and inputs are registered with it (plugin.py), not declared here
    #: ``vibench train --set hidden=512`` is checked against these (type from the default)
    options = {{"hidden": 256, "dropout": 0.1}}
    #: per-preset engine values (epochs, batch_size, lr, image_size, samples_per_epoch) and options
    presets = {{"quick": {{"epochs": 6, "batch_size": 32, "lr": 1e-3, "samples_per_epoch": 1200}},
               "paper": {{}}}}

    def sample_spec(self) -> SampleSpec:
        return SampleSpec("rpr_i")

    def build(self, context: ModelContext) -> nn.Module:
        self.context = context
        return {cls}Net(hidden=self.opts["hidden"], dropout=self.opts["dropout"])

    def loss(self, model: nn.Module, batch: dict[str, Any]) -> tuple[torch.Tensor, dict[str, float]]:
        dp, dq = model(batch["gyro"], batch["accel"])
        lp = (dp - batch["dp"]).abs().mean()
        lq = quaternion_multiplicative_error(dq, batch["dq"])
        return model.criterion(lp, lq), {{"loss_p": float(lp.detach()), "loss_q": float(lq.detach())}}

    def predict(self, model: nn.Module, batch: dict[str, Any]) -> dict[str, torch.Tensor]:
        dp, dq = model(batch["gyro"], batch["accel"])
        return {{"dp": dp, "dq": normalize_quat(dq)}}
'''

TEST = '''\
"""{distribution}'s tests; they run with the plugin installed (``pip install -e .``)."""

from __future__ import annotations

import importlib.metadata
import json

import pytest

try:
    importlib.metadata.distribution("{distribution}")
except importlib.metadata.PackageNotFoundError:
    pytest.skip("{distribution} is not installed (pip install -e .)", allow_module_level=True)


@pytest.fixture(autouse=True)
def _load_this_plugin(monkeypatch):
    """Load this plugin even where VIBENCH_LOAD_PLUGINS hides third-party plugins."""
    from vibench import plugins

    monkeypatch.setenv("VIBENCH_LOAD_PLUGINS", "{distribution}")
    plugins.reset()
    yield
    plugins.reset()


def test_plugin_is_installed():
    from typer.testing import CliRunner

    from vibench.cli import app

    res = CliRunner().invoke(app, ["plugins", "-f", "json"])
    assert res.exit_code == 0, res.output
    rows = {{r["name"]: r for r in json.loads(res.stdout)}}
    assert rows["{distribution}"]["status"] == "ok", rows["{distribution}"]["error"]


def test_conformance(tmp_path):
    """Build, train one epoch on a tiny dataset, predict, valid TUM, scored by vibench."""
    from vibench.testing import check_method

    check_method("{method}", workdir=tmp_path)
'''

README = """\
# {distribution}

A [vibench](https://pypi.org/project/vibench/) method plugin. It registers the method `{method}`
(task `rpr`, input `imu`): an MLP regressing the relative pose between consecutive frames from
the 200-sample IMU window centred on the interval between them.

```
pip install -e .
vibench methods                      # lists {method}, plugin {distribution}
vibench train -m {method} -d synthetic --preset quick
python -m pytest tests
```

Where things are:

- `src/{module}/__init__.py`: the `register_methods` hook (keep it free of heavy imports).
- `src/{module}/method.py`: the `vibench.api.Method` subclass: samples, model, loss, predictions,
  options (`--set key=value`) and presets (`--preset quick|paper`).
- `tests/`: discovery, and `vibench.testing.check_method("{method}")` (the conformance checks vibench
  runs on its own methods).

See vibench's README, "Writing a plugin", for the hooks and the method contract.
"""

CHANGELOG = """\
# Changelog

All notable changes to {distribution} are recorded here
([Keep a Changelog](https://keepachangelog.com/en/1.1.0/), semantic versioning).

## [Unreleased]

### Added
- Method `{method}` (rpr, imu), generated by `vibench plugins new {distribution}`.
"""

GITIGNORE = "__pycache__/\n*.egg-info/\nbuild/\ndist/\nruns/\n"


def render(names: PluginNames) -> dict[str, str]:
    """Relative path -> text of every file of the skeleton."""
    from vibench import __version__

    major, minor = (int(x) for x in __version__.split(".")[:2])
    values = {
        "distribution": names.distribution,
        "module": names.module,
        "method": names.method,
        "cls": names.cls,
        "vibench_floor": f"{major}.{minor}",
        "vibench_ceiling": f"{major}.{minor + 1}" if major == 0 else f"{major + 1}",
    }
    files = {
        "pyproject.toml": PYPROJECT,
        "README.md": README,
        "CHANGELOG.md": CHANGELOG,
        ".gitignore": GITIGNORE,
        f"src/{names.module}/__init__.py": INIT,
        f"src/{names.module}/method.py": METHOD,
        f"tests/test_{names.module}.py": TEST,
    }
    return {path: text.format(**values) for path, text in files.items()}


def new_plugin(name: str, directory: str | Path = ".") -> Path:
    """Write the skeleton of plugin ``name`` into ``directory/name``; refuses an existing folder."""
    names = PluginNames.of(name)
    target = Path(directory) / names.distribution
    if target.exists():
        raise VibenchError(f"{target} already exists; pick another name or `directory`")
    files = render(names)
    for rel, text in files.items():
        path = target / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return target


__all__ = ["PluginNames", "new_plugin", "render"]
