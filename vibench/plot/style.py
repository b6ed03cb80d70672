"""Colours, line styles and figure sizes shared by every figure; saving a figure atomically.

Colours are Paul Tol's *muted* qualitative scheme (colour-blind safe); ground truth is black. A
method keeps its colour in every figure: built-in methods have fixed slots, other names a slot
from a stable hash of the name. Past nine methods the line style changes too (solid, dashed,
dotted, dash-dot), so 10+ methods stay distinguishable in print and for colour-blind readers.
Legends with many entries get several columns below the axes.

``paper``: a single LaTeX column (3.4 in wide), 8 pt text, thin lines; ``default``: 6.4 in wide.
"""

from __future__ import annotations

import io
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402

from vibench.errors import UnknownNameError, VibenchError  # noqa: E402
from vibench.io_utils import atomic_open  # noqa: E402

#: Paul Tol's muted scheme (https://personal.sron.nl/~pault/), colour-blind safe.
PALETTE = ("#332288", "#88CCEE", "#44AA99", "#117733", "#999933", "#DDCC77", "#CC6677",
           "#882255", "#AA4499")
LINESTYLES = ("-", "--", ":", "-.")
GT_COLOUR = "#000000"
#: Built-in methods in a fixed order: each has its own colour (and, past nine, its own dashes).
KNOWN_METHODS = ("posenet", "imunet", "flownet", "concat", "ssf", "mmtm", "bnn", "auxilearn",
                 "mapnet", "concat-bilstm", "ssf-bilstm", "mapnet-pgo", "apr-rpr-pgo",
                 "mean-pose", "zero-motion", "constant-velocity")
STYLES = ("default", "paper")
FORMATS = {".png": "png", ".pdf": "pdf", ".svg": "svg"}

_RC = {
    "default": {"font.size": 10, "axes.titlesize": 10, "axes.labelsize": 10, "legend.fontsize": 8,
                "lines.linewidth": 1.4, "figure.dpi": 100, "savefig.dpi": 150},
    "paper": {"font.size": 8, "axes.titlesize": 8, "axes.labelsize": 8, "legend.fontsize": 6,
              "xtick.labelsize": 7, "ytick.labelsize": 7, "lines.linewidth": 0.9,
              "axes.linewidth": 0.6, "figure.dpi": 100, "savefig.dpi": 300, "font.family": "serif"},
}
_WIDTH = {"default": 6.4, "paper": 3.4}


@dataclass(frozen=True)
class LineStyle:
    color: str
    linestyle: str

    def kw(self) -> dict[str, Any]:
        return {"color": self.color, "linestyle": self.linestyle}


def base_method(name: str) -> str:
    """``"posenet (blur:3)"`` -> ``"posenet"``: the method a label's colour comes from."""
    return str(name).split(" (")[0].split("/")[0].strip()


def method_style(name: str) -> LineStyle:
    """The colour and dashes of a method, the same in every figure."""
    base = base_method(name)
    slot = KNOWN_METHODS.index(base) if base in KNOWN_METHODS else (
        len(KNOWN_METHODS) + zlib.crc32(base.encode()) % (len(PALETTE) * len(LINESTYLES)))
    return LineStyle(PALETTE[slot % len(PALETTE)], LINESTYLES[(slot // len(PALETTE)) % len(LINESTYLES)])


def distinct_styles(names: list[str]) -> dict[str, LineStyle]:
    """Styles for the labels of one figure. Each method keeps :func:`method_style` unless another
    method of the figure already has that colour (two plugin names hashed alike): it then takes
    the first colour still free. Further labels of one method (seeds, runs) differ by dashes."""
    out: dict[str, LineStyle] = {}
    of_method: dict[str, LineStyle] = {}
    owner: dict[str, str] = {}  # colour -> method
    repeats: dict[str, int] = {}
    for name in names:
        base = base_method(name)
        if base not in of_method:
            style = method_style(base)
            if owner.get(style.color, base) != base:
                free = [c for c in PALETTE if c not in owner]
                if free:
                    style = LineStyle(free[0], style.linestyle)
            owner.setdefault(style.color, base)
            of_method[base] = style
        style = of_method[base]
        k = repeats.get(base, 0)
        repeats[base] = k + 1
        if k:
            dash = LINESTYLES[(LINESTYLES.index(style.linestyle) + k) % len(LINESTYLES)]
            style = LineStyle(style.color, dash)
        out[name] = style
    return out


def check_style(style: str) -> None:
    if style not in STYLES:
        raise UnknownNameError("plot style", style, STYLES)


def figure(style: str, rows: int = 1, cols: int = 1, *, aspect: float = 0.75,
           projection: str | None = None, **kw: Any) -> tuple[Any, Any]:
    """A figure ``_WIDTH[style]`` wide with ``rows x cols`` axes (a 2-D array, squeeze=False);
    each axes ``aspect`` times as high as wide. Draw inside :func:`rc` of the same style."""
    check_style(style)
    width = _WIDTH[style]
    height = width * aspect * rows / cols
    fig, axes = plt.subplots(rows, cols, figsize=(width, max(height, 1.6)), squeeze=False,
                             subplot_kw={"projection": projection} if projection else None, **kw)
    fig.set_layout_engine("constrained")
    return fig, axes


def rc(style: str) -> Any:
    """Context of the style's rc parameters (text sizes, line widths)."""
    check_style(style)
    return plt.rc_context(_RC[style])


def legend(fig: Any, handles: list[Any], labels: list[str], style: str) -> None:
    """One legend for the whole figure, below the axes; several columns for many entries."""
    if not handles:
        return
    ncol = min(len(labels), 3 if style == "paper" else 4)  # 10+ entries: a block of rows
    fig.legend(handles, labels, loc="outside lower center", ncol=ncol, frameon=False,
               fontsize=_RC[style]["legend.fontsize"])


def format_of(path: str | Path) -> str:
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise UnknownNameError("figure file suffix", suffix or "(none)", FORMATS)
    return FORMATS[suffix]


def render(fig: Any, fmt: str, dpi: float | None = None, style: str = "default") -> bytes:
    """The figure as PNG, PDF or SVG bytes (closed afterwards)."""
    buf = io.BytesIO()
    try:
        with rc(style):
            kw: dict[str, Any] = {"format": fmt, "dpi": dpi or _RC[style]["savefig.dpi"]}
            if fmt == "svg":
                kw["metadata"] = {"Date": None}
            elif fmt == "pdf":
                kw["metadata"] = {"CreationDate": None}
            fig.savefig(buf, **kw)
    finally:
        plt.close(fig)
    return buf.getvalue()


def save(fig: Any, path: str | Path, dpi: float | None = None, style: str = "default") -> Path:
    """Write the figure to ``path`` (format from the suffix), atomically."""
    path = Path(path)
    fmt = format_of(path)
    if dpi is not None and dpi <= 0:
        plt.close(fig)
        raise VibenchError(f"--dpi must be positive, got {dpi}")
    data = render(fig, fmt, dpi, style)
    with atomic_open(path, "wb") as fh:
        fh.write(data)
    return path
