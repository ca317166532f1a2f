"""A swinging line drawn as the region its stroke covers, found per quarter-pixel strip.

A thinned line of a day (``plot.thin_indices``) keeps per time bin its lowest and highest
point, so that on a raster image it zigzags from the bottom to the top of its range in every
pixel column. Agg then rasterises a stroke of some 1,400 segments, each as tall as the
range: 0.3 s for the day's substation figure of 30 such lines. The region the stroke
covers is found here instead, strip by strip, from the round joins at its points and the
stroke's edges where it crosses the strips' boundaries, and filled as one polygon: the same
pixels, but for the antialiasing of the polygon's upper and lower edge.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import RendererAgg
from matplotlib.colors import to_rgba
from matplotlib.lines import Line2D
from matplotlib.path import Path
from matplotlib.transforms import IdentityTransform
from numpy.typing import NDArray

Floats = NDArray[np.float64]

#: Width of the vertical strips the covered region is found in (pixels): a quarter pixel,
#: so that the edges' antialiasing across a column is nearly the stroke's own.
STRIP_PX = 0.25


def _candidates(x: Floats, y: Floats, half_w: float, strip: float) -> tuple[NDArray[np.int64], Floats, Floats, Floats]:
    """Where the stroke of the polyline ``(x, y)`` (pixels, ``x`` not decreasing) reaches
    highest and lowest in each vertical strip ``strip`` pixels wide that it touches: (strip,
    x there, top, bottom), several per strip."""
    cols, xs, tops, bots = [], [], [], []
    # The round join (or cap) at each point: a disc, reaching into its own strip and some
    # neighbours; its height where it meets a strip is at its nearest x there.
    base = np.floor(x / strip).astype(np.int64)
    reach = int(np.ceil(half_w / strip))
    for k in range(-reach, reach + 1):
        col = base + k
        left = col * strip
        dx = np.maximum(np.maximum(left - x, x - (left + strip)), 0.0)
        ok = dx < half_w
        h = np.sqrt(half_w**2 - dx[ok] ** 2)
        cols.append(col[ok])
        xs.append(np.clip(x[ok], left[ok], left[ok] + strip))
        tops.append(y[ok] + h)
        bots.append(y[ok] - h)
    # A segment's straight edges where it crosses a strip's boundary: half the width times
    # sqrt(1 + slope^2) above and below it there, no further than its end points' joins.
    x0, x1, y0, y1 = x[:-1], x[1:], y[:-1], y[1:]
    first = np.ceil(x0 / strip).astype(np.int64)
    count = np.where(x1 > x0, np.floor(x1 / strip).astype(np.int64) - first + 1, 0).clip(min=0)
    seg = np.repeat(np.arange(len(x0)), count)
    b = first[seg] + np.arange(len(seg)) - np.repeat(np.cumsum(count) - count, count)
    xb = b * strip
    slope = (y1 - y0)[seg] / (x1 - x0)[seg]
    at = y0[seg] + (xb - x0[seg]) * slope
    edge = half_w * np.sqrt(1.0 + slope**2)
    top = np.minimum(at + edge, np.maximum(y0, y1)[seg] + half_w)
    bot = np.maximum(at - edge, np.minimum(y0, y1)[seg] - half_w)
    for col in (b - 1, b):
        cols.append(col)
        xs.append(xb)
        tops.append(top)
        bots.append(bot)
    return np.concatenate(cols), np.concatenate(xs), np.concatenate(tops), np.concatenate(bots)


def _per_column(cols: NDArray[np.int64], xs: Floats, values: Floats, highest: bool) -> tuple[Floats, Floats]:
    """Per strip (ascending, those with a value), the highest (or lowest) value and the x
    where it is."""
    lo = int(cols.min())
    at = cols - lo
    best = np.full(int(cols.max()) - lo + 1, -np.inf if highest else np.inf)
    (np.maximum if highest else np.minimum).at(best, at, values)
    x_best = np.empty_like(best)
    hit = values == best[at]
    x_best[at[hit]] = xs[hit]
    some = np.isfinite(best)
    return x_best[some], best[some]


def stroke_outline(x: Floats, y: Floats, half_w: float, strip: float = STRIP_PX) -> Floats:
    """The outline (pixels, closed) of the region that the stroke of half width ``half_w``
    of the polyline ``(x, y)`` covers, with ``x`` not decreasing and every value finite:
    through each strip's highest point from left to right, back through the lowest."""
    cols, xs, tops, bots = _candidates(x, y, half_w, strip)
    xu, yu = _per_column(cols, xs, tops, highest=True)
    xl, yl = _per_column(cols, xs, bots, highest=False)
    return np.column_stack((np.r_[xu, xl[::-1]], np.r_[yu, yl[::-1]]))


def _runs(finite: NDArray[np.bool_]) -> list[slice]:
    """The runs of consecutive True in ``finite`` (a line's pieces between its gaps)."""
    edges = np.flatnonzero(np.diff(np.r_[False, finite, False].astype(np.int8)))
    return [slice(lo, hi) for lo, hi in zip(edges[::2], edges[1::2])]


def swinging_share(x: Floats, y: Floats, width: float) -> float:
    """The share of the pixel columns holding points of the line ``(x, y)`` (pixels, finite,
    ``x`` not decreasing) in which it swings: its points there span more than twice the
    line's ``width`` and overlap the next column's by half the smaller span (a line that
    rises or falls steeply moves its span from column to column instead)."""
    col = np.floor(x).astype(np.int64)
    starts = np.flatnonzero(np.r_[True, col[1:] != col[:-1]])
    lo, hi = np.minimum.reduceat(y, starts), np.maximum.reduceat(y, starts)
    span = hi - lo
    overlap = np.minimum(hi[:-1], hi[1:]) - np.maximum(lo[:-1], lo[1:])
    swings = (span[:-1] > 2.0 * width) & (overlap >= 0.5 * np.minimum(span[:-1], span[1:]))
    return float(swings.sum() / len(starts))


class ColumnLine(Line2D):
    """A line that, on an Agg canvas and when it swings from low to high in most pixel
    columns it spans (a thinned day's line, :func:`swinging_share`), is drawn as the
    region its stroke covers (:func:`stroke_outline`); otherwise (a smooth curve, whose sloped
    edges the stroke draws better), on a vector canvas, or with dashes, markers or effects,
    as any line. Its data, style and legend entry are a :class:`~matplotlib.lines.Line2D`'s."""

    #: The share of its columns in which a line must swing to be drawn as its region (the
    #: day's substation lines: 0.79-0.90; smoother thinned lines, as the stray current's of
    #: the example: 0.14 at most).
    min_swinging_share = 0.5

    def _styled(self) -> bool:
        """Dashes, markers, steps, effects or no width: left to the line's own drawing."""
        return bool(
            self.get_linestyle() not in ("-", "solid")
            or self.get_marker() not in (None, "None", "none", "")
            or self.get_path_effects()
            or self.get_drawstyle() != "default"
            or self.get_linewidth() <= 0
        )

    def draw(self, renderer: Any) -> None:
        if not self.get_visible():
            return
        xy = self.get_transform().transform(self.get_path().vertices)
        if isinstance(renderer, RendererAgg) and not self._styled() and self._swings(xy, renderer.dpi):
            self._draw_outline(renderer, xy)
        else:
            super().draw(renderer)

    def _swings(self, xy: Floats, dpi: float) -> bool:
        """Whether the line (pixels ``xy``) is in time order and swings in most columns."""
        finite = np.isfinite(xy).all(axis=1)
        x, y = xy[finite, 0], xy[finite, 1]
        if len(x) < 2 or not np.all(x[1:] >= x[:-1]):
            return False
        return swinging_share(x, y, self._width_px(dpi)) >= self.min_swinging_share

    def _width_px(self, dpi: float) -> float:
        """The line's width in pixels (its width is in points)."""
        return float(self.get_linewidth()) * dpi / 72.0

    def _draw_outline(self, renderer: Any, xy: Floats) -> None:
        """Fill the region the stroke covers, a polygon per piece between gaps."""
        x, y = xy[:, 0], xy[:, 1]
        finite = np.isfinite(x) & np.isfinite(y)
        half_w = self._width_px(renderer.dpi) / 2.0
        outlines = [stroke_outline(x[r], y[r], half_w) for r in _runs(finite)]
        path = Path.make_compound_path(*(Path(o, closed=True) for o in outlines))
        renderer.open_group("line2d", self.get_gid())
        gc = renderer.new_gc()
        if self.get_clip_on():
            gc.set_clip_rectangle(self.get_clip_box())
            gc.set_clip_path(self.get_clip_path())
        gc.set_antialiased(self.get_antialiased())
        gc.set_linewidth(0.0)
        gc.set_snap(False)
        rgba = to_rgba(self.get_color(), self.get_alpha())
        gc.set_foreground(rgba, isRGBA=True)
        renderer.draw_path(gc, path, IdentityTransform(), rgba)
        gc.restore()
        renderer.close_group("line2d")
        self.stale = False
