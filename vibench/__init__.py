"""vibench: a benchmark toolkit for deep visual-inertial pose regression.

The package top level stays cheap to import (no numpy, no torch): it exposes the version and the
pluggy ``hookimpl`` marker that plugin authors decorate their registration hooks with.
"""

from vibench.hookspecs import hookimpl

__version__ = "0.3.0"

__all__ = ["__version__", "hookimpl"]
