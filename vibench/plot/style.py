"""Colours, line styles and figure sizes shared by every figure; saving a figure atomically.

Twenty colours: Paul Tol's *muted* qualitative scheme (colour-blind safe) first, then eleven more
from Tol's other schemes, picked so that no two of the twenty are closer (CIE76 distance in Lab)
than the closest pair of the muted scheme itself; ground truth is black. A method keeps its colour
in every figure: each built-in method has its own fixed colour, other names one of the four
colours no built-in method has (from a stable hash of the name). Within a figure every method
gets a colour of its own (up to twenty methods): a plugin name that meets a colour already taken
takes a free one, and the built-in methods never move. Past twenty methods the line style changes
too (solid, dashed, dotted, dash-dot). Legends with many entries get several columns below the
axes.

``paper``: a single LaTeX column (3.4 in wide), 8 pt text, thin lines; ``default``: 6.4 in wide.
"""

from __future__ import annotations

import io
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402

from vibench.errors import UnknownNameError, VibenchError  # noqa: E402
from vibench.files.atomic import atomic_open  # noqa: E402

if TYPE_CHECKING:
    from matplotlib.typing import RcKeyType

#: Paul Tol's muted scheme (https://personal.sron.nl/~pault/), colour-blind safe, then eleven
#: colours of his vibrant, light, discrete-rainbow and dark schemes, chosen greedily (farthest in
#: Lab from those already in) from his palettes without greys: the closest pair of the twenty is
#: the muted scheme's own (olive and sand). The vivid ones go to the fusion methods most often
#: drawn beside the baselines (apr-rpr-pgo red, mapnet-pgo blue), dark olive and maroon to the
#: references mean-pose and zero-motion.
PALETTE = (
    "#332288",
    "#88CCEE",
    "#44AA99",
    "#117733",
    "#999933",
    "#DDCC77",
    "#CC6677",
    "#882255",
    "#AA4499",
    "#F1932D",
    "#EE3377",
    "#1965B0",
    "#DC050C",
    "#666633",
    "#72190E",
    "#90C987",
    "#EE8866",
    "#D1BBD7",
    "#AE76A3",
    "#BBCC33",
)
LINESTYLES = ("-", "--", ":", "-.")
GT_COLOUR = "#000000"
#: Built-in methods in a fixed order: method k has ``PALETTE[k]``, the same in every figure.
KNOWN_METHODS = (
    "posenet",
    "imunet",
    "flownet",
    "concat",
    "ssf",
    "mmtm",
    "bnn",
    "auxilearn",
    "mapnet",
    "concat-bilstm",
    "ssf-bilstm",
    "mapnet-pgo",
    "apr-rpr-pgo",
    "mean-pose",
    "zero-motion",
    "constant-velocity",
)
#: The colours of other names (plugins): those no built-in method has.
OTHER_COLOURS = PALETTE[len(KNOWN_METHODS) :]
STYLES = ("default", "paper")
FORMATS = {".png": "png", ".pdf": "pdf", ".svg": "svg"}

_RC: dict[str, dict[RcKeyType, Any]] = {
    "default": {
        "font.size": 10,
        "axes.titlesize": 10,
        "axes.labelsize": 10,
        "legend.fontsize": 8,
        "lines.linewidth": 1.4,
        "figure.dpi": 100,
        "savefig.dpi": 150,
    },
    "paper": {
        "font.size": 8,
        "axes.titlesize": 8,
        "axes.labelsize": 8,
        "legend.fontsize": 6,
        "xtick.labelsize": 7,
        "ytick.labelsize": 7,
        "lines.linewidth": 0.9,
        "axes.linewidth": 0.6,
        "figure.dpi": 100,
        "savefig.dpi": 300,
        "font.family": "serif",
    },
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
    """The colour and dashes of a method, the same in every figure: a built-in method's own
    colour, another name one of :data:`OTHER_COLOURS` from a hash of the name; solid."""
    base = base_method(name)
    if base in KNOWN_METHODS:
        return LineStyle(PALETTE[KNOWN_METHODS.index(base)], "-")
    return LineStyle(OTHER_COLOURS[zlib.crc32(base.encode()) % len(OTHER_COLOURS)], "-")


def distinct_styles(names: list[str]) -> dict[str, LineStyle]:
    """Styles for the labels of one figure, a colour per method for up to ``len(PALETTE)``
    methods. Built-in methods keep :func:`method_style`; another method keeps its own unless the
    colour is taken in this figure (by a built-in method anywhere in ``names``, or by an earlier
    name): it then takes the first free colour, those of no built-in method first. Past twenty
    methods colours repeat with other dashes. Further labels of one method (seeds, runs) differ
    by dashes."""
    bases = list(dict.fromkeys(base_method(n) for n in names))
    taken = {method_style(b).color for b in bases if b in KNOWN_METHODS}
    spare = list(dict.fromkeys((*OTHER_COLOURS, *PALETTE)))  # those of no built-in method first
    of_method: dict[str, LineStyle] = {}
    for k, base in enumerate(bases):
        style = method_style(base)
        if base not in KNOWN_METHODS:
            if style.color in taken:
                free = [c for c in spare if c not in taken]
                style = (
                    LineStyle(free[0], "-")
                    if free
                    else LineStyle(
                        PALETTE[k % len(PALETTE)], LINESTYLES[(k // len(PALETTE) + 1) % len(LINESTYLES)]
                    )
                )
            taken.add(style.color)
        of_method[base] = style
    out: dict[str, LineStyle] = {}
    repeats: dict[str, int] = {}
    for name in names:
        base = base_method(name)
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


def figure(
    style: str,
    rows: int = 1,
    cols: int = 1,
    *,
    aspect: float = 0.75,
    projection: str | None = None,
    **kw: Any,
) -> tuple[Any, Any]:
    """A figure ``_WIDTH[style]`` wide with ``rows x cols`` axes (a 2-D array, squeeze=False);
    each axes ``aspect`` times as high as wide. Draw inside :func:`rc` of the same style."""
    check_style(style)
    width = _WIDTH[style]
    height = width * aspect * rows / cols
    fig, axes = plt.subplots(
        rows,
        cols,
        figsize=(width, max(height, 1.6)),
        squeeze=False,
        subplot_kw={"projection": projection} if projection else None,
        **kw,
    )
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
    fig.legend(
        handles,
        labels,
        loc="outside lower center",
        ncol=ncol,
        frameon=False,
        fontsize=_RC[style]["legend.fontsize"],
    )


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
        raise VibenchError(f"`dpi` must be positive, got {dpi}")
    data = render(fig, fmt, dpi, style)
    with atomic_open(path, "wb") as fh:
        fh.write(data)
    return path
