# ctlib/course/canvas.py - a matplotlib figure on a live canvas, redrawn as little as possible
"""Live figures for the dashboards: ipympl canvases that redraw only what changed.

* :class:`LiveFigure` keeps a figure's background and, after an update, draws only the
  artists that change over it (blitting); a slider's step then costs a few ms.
* Limits stick while the data fit them (:func:`sticky`), so small steps need no full drawing;
  when they change, only the axes concerned are drawn again.
* Texts and legends are drawn once and blended from kept sprites while they stay the same.
* Every frame is the whole picture (a lost frame is then harmless), encoded by
  :func:`ctlib.course.png.frame_png` in 1-2 ms.
"""
from __future__ import annotations

import base64
import warnings

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg
from matplotlib.layout_engine import ConstrainedLayoutEngine
from matplotlib.legend import Legend
from matplotlib.text import Text
from matplotlib.transforms import Bbox

from .figures import fitted_range
from .png import frame_png, png_bytes, prepare

__all__ = ["LiveFigure", "sticky", "shown_tick_labels"]


def sticky(now, old, log=False, margin=0.2, data=None, fill=1 / 3):
    """The limits to show, given those ``update`` asks for (``now``) and those shown (``old``).

    ``data`` is the range the data take inside ``now`` (``now`` less its pad; default
    ``now``).  ``old`` while the data lie inside it and ``now`` spans at least ``fill`` of
    it.  When the data pass ``old`` on a side, that side grows to ``margin`` of ``now``'s
    span beyond ``now`` and the other side stays, if ``now`` still spans ``fill`` of the
    result; otherwise (and when ``now`` spans less than ``fill`` of ``old``) ``now`` is
    taken, with the margin on the sides where the data pass ``old``.  In decades on a log
    axis.  Non-finite or, on a log axis, non-positive limits are taken as they are.

    ``fill`` = 1/3 lets a slider wiggle between two steps whose data differ by up to
    about 2.8 times (one step of limits rounded to 1, 2 or 5 x 10^k) without the axis
    jumping back and forth; the data then fill at least a third of it.
    """
    (a, b), (c, d) = sorted(now), sorted(old)
    p, q = sorted(data) if data is not None else (a, b)
    if not all(np.isfinite([a, b, c, d, p, q])) or (log and min(a, c, p) <= 0):
        return now
    there, back = (np.log10, lambda x: 10.0 ** x) if log else (float, float)
    fa, fb, fc, fd, fp, fq = (there(x) for x in (a, b, c, d, p, q))
    span = fb - fa
    below, above = fp < fc, fq > fd                # where the data leave the limits shown
    if not (below or above) and span >= fill * (fd - fc):
        return old
    lo, hi = (fa - margin * span if below else fa), (fb + margin * span if above else fb)
    if below or above:                          # the data left: grow on that side, keep the other
        grown = (min(lo, fc) if below else fc, max(hi, fd) if above else fd)
        if span >= fill * (grown[1] - grown[0]):
            lo, hi = grown
    out = (float(back(lo)), float(back(hi)))
    return out[::-1] if now[0] > now[1] else out


class _Sprites:
    """Texts and legends drawn once and then laid over the canvas while they stay the same.

    Rendering text is most of a blit's cost (a legend of four entries: 5-15 ms on 2 cores),
    yet titles, legends and labels rarely change from one slider step to the next.  Each is
    drawn once on a transparent canvas; while its text, colours, font, place and size are
    unchanged, its pixels are alpha-blended over the frame (about 0.2 ms).  A text or legend
    that changed is drawn again.  The blend equals Agg's own drawing to within 2 of 255
    levels (rounding).
    """

    def __init__(self):
        self._cache = {}      # id(artist) -> (what, bounds, place, rows, cols, colour * alpha, 1 - alpha)
        self._renderer = None

    @staticmethod
    def _what(artist):
        """What a sprite shows: the text, colour and font (a legend: those of its entries and
        title, and the look of its handles)."""
        if isinstance(artist, Legend):
            texts = [*artist.get_texts(), artist.get_title()]
            return (tuple((t.get_text(), str(t.get_color()), hash(t.get_fontproperties())) for t in texts),
                    tuple(_look(h) for h in artist.legend_handles), artist.get_frame_on())
        return (artist.get_text(), str(artist.get_color()), hash(artist.get_fontproperties()),
                artist.get_rotation(), artist.get_alpha(), artist.get_ha(), artist.get_va(),
                artist.get_bbox_patch() is not None, artist.get_zorder())

    @staticmethod
    def _place(artist, renderer):
        """Where a text or legend lies, read without laying it out (None: a legend placed
        "best", or a text whose transform is not affine; their box is asked for each time).

        A text's position and transform, with :meth:`_what`'s text, font, size, rotation
        and alignment, fix its box; asking matplotlib for the box (the layout) costs 0.3 ms.
        A legend at a fixed place: its location code, the box it is anchored to and what
        :meth:`_what` reads fix its box (asking costs 0.8-1.2 ms a legend).  matplotlib
        (3.11) keeps the location in ``Legend._loc`` and has no public getter for it; a
        legend without it is asked each time.
        """
        if isinstance(artist, Legend):
            loc = getattr(artist, "_loc", 0)
            if isinstance(loc, (int, np.integer)) and loc == 0:        # "best": it follows the data
                return None
            return (str(loc), tuple(artist.get_bbox_to_anchor().bounds), renderer.width, renderer.height,
                    renderer.dpi)
        if not artist.get_transform().is_affine:
            return None
        return (tuple(artist.get_unitless_position()), artist.get_transform().get_matrix().tobytes(),
                artist.get_rotation_mode(), artist.get_linespacing(), artist.get_wrap(),
                artist.get_transform_rotates_text(), renderer.width, renderer.height, renderer.dpi)

    def draw(self, artist, canvas):
        renderer = canvas.get_renderer()
        what, place = self._what(artist), self._place(artist, renderer)
        hit = self._cache.get(id(artist))
        if hit is None or hit[0] != what or place is None or hit[2] != place:
            box = artist.get_window_extent(renderer)
            bounds = tuple(np.round(box.bounds, 3))
            if hit is None or hit[:2] != (what, bounds):          # new text or a new box: draw it
                hit = (what, bounds, place, *self._render(artist, box, renderer))
            self._cache[id(artist)] = hit = (what, bounds, place, *hit[3:])
        rows, cols, paint, keep = hit[3:]
        if paint is None:
            return
        dst = np.asarray(canvas.buffer_rgba())[rows, cols, :3]
        dst[...] = (paint + dst * keep + 0.5).astype(np.uint8)

    def _render(self, artist, box, renderer):
        w, h = int(renderer.width), int(renderer.height)
        if self._renderer is None or (self._renderer.width, self._renderer.height) != (w, h):
            self._renderer = RendererAgg(w, h, renderer.dpi)
        self._renderer.clear()                    # transparent
        artist.draw(self._renderer)
        r0, r1 = max(0, int(h - box.y1) - 3), min(h, int(h - box.y0) + 4)
        c0, c1 = max(0, int(box.x0) - 3), min(w, int(box.x1) + 4)
        if r1 <= r0 or c1 <= c0:
            return slice(0, 0), slice(0, 0), None, None
        sprite = np.asarray(self._renderer.buffer_rgba())[r0:r1, c0:c1].astype(np.float32)
        alpha = sprite[..., 3:4] / 255.0
        return slice(r0, r1), slice(c0, c1), sprite[..., :3] * alpha, 1.0 - alpha


def _look(artist):
    """How a legend's handle is drawn: its colours, line, marker, alpha and visibility."""
    out = []
    for name in ("get_color", "get_linestyle", "get_linewidth", "get_marker", "get_markersize",
                 "get_markerfacecolor", "get_markeredgecolor", "get_facecolor", "get_edgecolor",
                 "get_hatch", "get_alpha", "get_visible"):
        get = getattr(artist, name, None)
        if get is not None:
            out.append(str(get()))
    return type(artist).__name__, tuple(out)


def _pixels(boxes, renderer, pad=1):
    """The canvas rows and columns ``(row0, row1, col0, col1)`` that cover display boxes, ``pad`` wider.

    Not clipped to the canvas: a region may pass its edges (a label cut off).
    """
    x0 = min(b.x0 for b in boxes); x1 = max(b.x1 for b in boxes)
    y0 = min(b.y0 for b in boxes); y1 = max(b.y1 for b in boxes)
    h = int(renderer.height)
    return (int(np.floor(h - y1)) - pad, int(np.ceil(h - y0)) + pad, int(np.floor(x0)) - pad, int(np.ceil(x1)) + pad)


def _depth(a, b):
    """How far two regions ``(row0, row1, col0, col1)`` reach into each other (pixels, 0: apart).

    The shorter side of the rectangle they share: two panels whose labels touch share a
    thin band, whose depth stays the same when both grow along it.
    """
    return max(0, min(min(a[1], b[1]) - max(a[0], b[0]), min(a[3], b[3]) - max(a[2], b[2])))


def _union(a, b):
    """The smallest pixel region ``(row0, row1, col0, col1)`` holding both."""
    return min(a[0], b[0]), max(a[1], b[1]), min(a[2], b[2]), max(a[3], b[3])


def _overlap(a, b):
    """Whether two pixel regions ``(row0, row1, col0, col1)`` share a pixel."""
    return _depth(a, b) > 0


def shown_tick_labels(axis):
    """The major tick labels of a matplotlib axis that lie in its view (and have text)."""
    lo, hi = sorted(axis.get_view_interval())
    return [label for loc, label in zip(axis.get_majorticklocs(), axis.get_majorticklabels())
            if lo <= loc <= hi and label.get_text()]


def _legend_texts(ax):
    legend = ax.get_legend()
    return None if legend is None else (id(legend), tuple(t.get_text() for t in legend.get_texts()))


class LiveFigure:
    """A figure on an ipympl canvas, redrawn as little as possible.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    moving : callable, optional
        Returns the artists a frame moves (:meth:`draw_frame`), e.g. an arm and time markers.

    :meth:`draw` after the figure's artists changed: while the axes keep their limits,
    labels and set of artists, only the changed artists (lines, texts, titles, legends
    over their axes) are drawn over a kept background and ipympl sends the pixels that
    changed.  When only some axes' limits changed, only those axes are drawn again, in
    the layout they have (:meth:`_draw_axes_only`); otherwise the whole figure is drawn,
    keeping the layout when only limits changed and the tick labels still fit, else with
    a new layout.  ``blits``, ``axes_draws``, ``full_draws`` and ``full_reason`` say what
    happened.
    """

    #: Keep the axes' limits while the data fit them (see :meth:`_keep_limits`).
    sticky_limits = True
    #: Widest live canvas (pixels): JupyterLab's output area beside an open side bar on a
    #: 1280-pixel screen.  A wider figure is drawn at a lower resolution to fit.
    max_width_px = 820
    #: Pixels a constrained layout keeps free at the figure's left edge: y tick labels that
    #: get wider (a minus sign, one more digit) push their axis label into them, and only
    #: the axes is drawn again; without them the leftmost panels would need a new layout.
    left_room_px = 24

    def __init__(self, fig, moving=None):
        self.fig = fig
        self.moving = moving or (lambda: [])
        self.full_draws = self.blits = self.axes_draws = 0
        self.full_reason = ""
        self._background = self._frame_background = self._key = None
        self._sprites = _Sprites()
        self._inside = {}                        # (legend, axes box) -> the legend lies over its axes
        self._shown = {}
        self._regions = {}                       # axes -> the pixels its background covers (see _region)
        self.canvas = self._make_canvas()

    def invalidate(self):
        """Forget the kept background: the next :meth:`draw` draws the whole figure."""
        self._background = None

    def _animated(self):
        """The artists an update changes: data, texts, titles, legends (drawn over the background).

        A legend outside its axes is part of the background (its texts are in the layout
        key): no line can cross it, and drawing it costs about 6 ms a frame.
        """
        out = []
        for ax in self.fig.axes:
            out += [*ax.lines, *ax.collections, *ax.patches, *ax.texts, *ax.images, ax.title]
            legend = ax.get_legend()
            if legend is not None and self._over_axes(legend, ax):
                out.append(legend)
        return out

    def _over_axes(self, legend, ax):
        """Whether a legend lies over its axes (asked once per legend: 'best' places cost ms)."""
        key = (id(legend), tuple(ax.bbox.bounds))
        if key not in self._inside:
            self._inside[key] = legend.get_window_extent(self.fig.canvas.get_renderer()).overlaps(ax.bbox)
        return self._inside[key]

    def _layout_key(self):
        """What the background shows: when it changes, the whole figure is drawn again."""
        key = [tuple(map(id, self.fig.axes)), tuple(self.fig.get_size_inches()),
               tuple(t.get_text() for t in self.fig.texts)]
        for ax in self.fig.axes:
            key.append((ax.get_visible(), ax.get_position().bounds, ax.get_xlim(), ax.get_ylim(),
                        ax.get_xscale(), ax.get_yscale(), ax.get_xlabel(), ax.get_ylabel(),
                        ax.get_title("left"), ax.get_title("right"),
                        tuple(map(id, ax.lines)), tuple(map(id, ax.collections)),
                        tuple(map(id, ax.patches)), tuple(map(id, ax.texts)), tuple(map(id, ax.images)),
                        _legend_texts(ax)))
        return tuple(key)

    def _difference(self, key):
        """Why the background is redrawn (for the record): what changed in the layout key."""
        if self._key is None:
            return "first drawing"
        if len(key) != len(self._key) or key[0] != self._key[0]:
            return "the figure's axes changed"
        names = ("visible", "position", "x limits", "y limits", "x scale", "y scale", "x label", "y label",
                 "left title", "right title", "lines", "collections", "patches", "texts", "images", "legend")
        for k, (a, b) in enumerate(zip(key[3:], self._key[3:])):
            changed = [n for n, x, y in zip(names, a, b) if x != y]
            if changed:
                return f"axes {k + 1}: {', '.join(changed)}"
        return "figure size or texts"

    def _draw_animated(self):
        """Draw the changing artists over the background; the moving arm last, over a kept copy."""
        moving = set(self.moving())
        renderer = self.fig.canvas.get_renderer()     # what ax.draw_artist(a) fetches for each a
        for artist in self._animated():      # each belongs to an axes (see _animated)
            if not artist.get_visible() or artist in moving:
                continue
            if isinstance(artist, (Text, Legend)) and artist.axes.name == "rectilinear":
                self._sprites.draw(artist, self.fig.canvas)
            else:
                artist.draw(renderer)
        if moving:
            self._frame_background = self.fig.canvas.copy_from_bbox(self.fig.bbox)
            self._draw_moving()

    def _draw_moving(self):
        renderer = self.fig.canvas.get_renderer()
        for artist in self.moving():
            if artist.get_visible():
                artist.draw(renderer)

    def draw_frame(self):
        """Redraw only the moving artists (the arm, the time markers) over the figure as last drawn."""
        if self._frame_background is None or self._layout_key() != self._key:
            self.draw()
        else:
            self.fig.canvas.restore_region(self._frame_background)
            self._draw_moving()
            self.fig.canvas.blit(self.fig.bbox)

    _LIMITS = (2, 3)                            # where the x and y limits sit in an axes' key

    def _limits_only(self, key):
        """True when the layout key differs from the last one only in axes' limits."""
        if self._key is None or len(key) != len(self._key) or key[:3] != self._key[:3]:
            return False
        strip = lambda k: tuple(v for i, v in enumerate(k) if i not in self._LIMITS)
        return all(strip(a) == strip(b) for a, b in zip(key[3:], self._key[3:]))

    def _region(self, ax):
        """Where ``ax``'s background lies: ``(row0, row1, col0, col1)`` of the canvas (None: hidden).

        For a plain 2-D axes: its box with its spines and ticks, the tick labels, offset
        text and axis labels of both axes, and a legend that is background (outside the
        axes).  For others (3-D) the box matplotlib gives for the whole axes.  Either is
        1 pixel wider on every side, for antialiasing.
        """
        if not ax.get_visible():
            return None
        renderer = self.fig.canvas.get_renderer()
        if not self._drawable(ax):
            return _pixels([ax.get_tightbbox(renderer)], renderer, pad=2)
        px = self.fig.dpi / 72.0
        ticks = max((t.tick1line.get_markersize() for axis in (ax.xaxis, ax.yaxis)
                     for t in axis.get_major_ticks()[:1] + axis.get_minor_ticks()[:1]), default=0.0)
        side = lambda axis, names: (ticks + 1.0) * px if axis.get_ticks_position() in names else px
        box = ax.bbox                            # 1 point for the spines; the ticks on their sides
        boxes = [Bbox.from_extents(box.x0 - side(ax.yaxis, ("left", "default", "unknown")),
                                   box.y0 - side(ax.xaxis, ("bottom", "default", "unknown")),
                                   box.x1 + side(ax.yaxis, ("right", "default", "unknown")),
                                   box.y1 + side(ax.xaxis, ("top", "default", "unknown")))]
        boxes += [b for b in (ax.xaxis.get_tightbbox(renderer), ax.yaxis.get_tightbbox(renderer)) if b is not None]
        legend = ax.get_legend()
        if legend is not None and not legend.get_animated():
            boxes.append(legend.get_window_extent(renderer))
        return _pixels(boxes, renderer)

    @staticmethod
    def _drawable(ax):
        """Whether :meth:`_region` holds all ``ax`` draws behind its data, so it can be drawn alone.

        Not for 3-D axes, side titles, inset axes or added artists (they may lie elsewhere).
        """
        return (ax.name == "rectilinear" and not ax.get_title("left") and not ax.get_title("right")
                and not ax.child_axes and not ax.artists)

    def _figure_regions(self):
        """Pixels of the figure's own texts and legends (None: the figure draws more than those)."""
        fig = self.fig
        if fig.lines or fig.patches or fig.images or fig.artists or fig.subfigs:
            return None
        renderer = fig.canvas.get_renderer()
        return [_pixels([a.get_window_extent(renderer)], renderer) for a in [*fig.texts, *fig.legends]
                if a.get_visible()]

    def _crowded(self, old, new):
        """Whether axes drawn with new tick labels need a new layout (``old``, ``new``: their regions).

        A tick label that got wider pushes its axis label outwards, into the margin the
        layout left (and :attr:`left_room_px`).  That is fine while each axes' region
        reaches no further past the figure's edges and no deeper into any other axes than
        it did; else labels would be cut off or overlap, and the layout must be made again.
        Both maps give :meth:`_region` per axes (None: hidden).
        """
        renderer = self.fig.canvas.get_renderer()
        h, w = int(renderer.height), int(renderer.width)
        old = {ax: r for ax, r in old.items() if r is not None}
        new = {ax: new.get(ax, r) for ax, r in old.items()}
        for ax, r in new.items():
            o = old[ax]
            if r is None or r == o:
                continue
            if r[0] < min(0, o[0]) or r[2] < min(0, o[2]) or r[1] > max(h, o[1]) or r[3] > max(w, o[3]):
                return True
            if any(_depth(r, new[other]) > _depth(o, old[other]) for other in old
                   if other is not ax and new[other] is not None):
                return True
        return False

    def _draw_axes_only(self, key):
        """After a change of limits only: draw only the axes whose limits changed, if it can.

        Over the kept background, the pixels each such axes covers (before and after,
        :meth:`_region`) are painted with the figure's colour and the axes is drawn there,
        without its animated artists, in the layout it has.  A neighbour whose pixels those
        reach is drawn again too.  It cannot when they reach a figure text or an axes that
        cannot be drawn alone (3-D), or when new tick labels need more room than the layout
        gave (:meth:`_crowded`); then the caller draws the whole figure.  A change of one panel's
        limits then costs that panel's drawing (10-50 ms) instead of the figure's
        (100-400 ms).  Returns ``"drawn"``, ``"needs room"`` (a new layout is needed) or
        ``"cannot"``.
        """
        colour = np.asarray(self.fig.patch.get_facecolor())
        if self._key is None or self._background is None or colour[3] < 1.0:
            return "cannot"
        axes = self.fig.axes
        changed = [k for k, (a, b) in enumerate(zip(key[3:], self._key[3:])) if a != b]
        now = {k: self._region(axes[k]) for k in changed}          # (the new tick labels are set here)
        if self._crowded(self._regions, {**self._regions, **{axes[k]: r for k, r in now.items()}}):
            return "needs room"                  # labels need more room: a new layout
        regions = [self._regions.get(ax) for ax in axes]
        for k in changed:
            if regions[k] is not None and now[k] is not None:
                regions[k] = _union(regions[k], now[k])
        drawn, grown = set(changed), True
        while grown:                             # and the neighbours those pixels reach
            grown = False
            for k, region in enumerate(regions):
                if k not in drawn and region is not None and any(
                        regions[j] is not None and _overlap(region, regions[j]) for j in drawn):
                    drawn.add(k)
                    grown = True
        around = self._figure_regions()
        if (around is None or not all(self._drawable(axes[k]) for k in drawn)
                or any(regions[k] is None and axes[k].get_visible() for k in drawn)
                or any(_overlap(regions[k], r) for k in drawn if regions[k] is not None for r in around)):
            return "cannot"
        canvas = self.fig.canvas
        canvas.restore_region(self._background)
        pixels = np.asarray(canvas.buffer_rgba())
        rgba = np.round(255 * colour).astype(np.uint8)
        for k in drawn:
            if regions[k] is not None:
                r0, r1, c0, c1 = regions[k]
                pixels[max(0, r0):max(0, r1), max(0, c0):max(0, c1)] = rgba
        renderer = canvas.get_renderer()
        for k in sorted(drawn):                  # in the figure's order, as a whole drawing
            self._draw_axes(axes[k], renderer)
        if self._layout_key() != key:
            return "cannot"                      # the drawing moved an axes (an aspect): draw it all
        self._regions.update({axes[k]: now[k] for k in changed})
        self._keep_background(key)
        canvas.blit(self.fig.bbox)              # one frame: the whole picture (see _fast_canvas)
        return "drawn"

    def _draw_axes(self, ax, renderer):
        """Draw one axes without its animated artists; a legend outside it from its kept sprite.

        Such a legend lies over nothing but the figure's colour, so its sprite blended
        there equals its drawing (to 2 of 255 levels) at a tenth of the cost (5-15 ms).
        """
        legend = ax.get_legend()
        if legend is None or not legend.get_visible() or legend.get_animated():
            ax.draw(renderer)
            return
        legend.set_visible(False)
        try:
            ax.draw(renderer)
        finally:
            legend.set_visible(True)
        self._sprites.draw(legend, self.fig.canvas)

    def _draw_in_layout(self):
        """Draw the whole figure keeping the last layout; False if new tick labels need more room.

        The layout (constrained) is half the cost of a full drawing.  When only limits
        changed, the figure is drawn with the axes where they are; unless the new tick
        labels crowd the figure's edges or other axes (:meth:`_crowded`), that drawing is
        sent.  Otherwise nothing is sent and the caller draws with a new layout, so labels
        never overlap.
        """
        if self._key is None:
            return False
        canvas, engine = self.fig.canvas, self.fig.get_layout_engine()
        old = dict(self._regions)
        self.fig.set_layout_engine("none")
        try:
            FigureCanvasAgg.draw(canvas)        # no frame yet; _on_draw keeps the background, new regions
        finally:
            self.fig.set_layout_engine(engine)
        if self._crowded(old, self._regions):
            return False
        canvas._png_is_old = True
        canvas.manager.refresh_all()            # send the frame drawn
        self.full_reason += " (layout kept)"
        return True

    def _on_draw(self, event):
        """After any full drawing (ours, or one the browser asks for): keep the background."""
        self._regions = {ax: self._region(ax) for ax in self.fig.axes}
        self._keep_background(self._layout_key())

    def _keep_background(self, key):
        """Keep the canvas as the background of what ``key`` describes, then draw the animated artists."""
        self._background = self.fig.canvas.copy_from_bbox(self.fig.bbox)
        self._shown = {ax: (ax.get_xlim(), ax.get_ylim(), ax.get_xscale(), ax.get_yscale())
                       for ax in self.fig.axes}
        self._key = key
        self._draw_animated()

    def _keep_limits(self):
        """Axes keep the limits they show while the new data fit them and fill a third of them.

        ``update`` may refit its axes at every call; a slider's small step then changes
        the limits a little, which would cost a full drawing (tens of ms more) and make
        the axes jitter.  So the shown limits stay while the data lie inside them and the
        limits ``update`` asks for span at least a third of them.  The data are what
        :func:`ctlib.course.figures.fit_limits` fitted the y limits to, if it set them
        (its pad may pass the limits shown), else the limits asked for.  When the data
        leave an axis, it grows 20 % beyond them on that side, so that the next small
        steps fit too.  (``sticky_limits = False`` turns all this off.)
        """
        for ax, (xlim, ylim, xscale, yscale) in self._shown.items():
            if ax not in self.fig.axes or (ax.get_xscale(), ax.get_yscale()) != (xscale, yscale):
                continue
            for now, old, log, setter, data in (
                    (ax.get_xlim(), xlim, xscale == "log", ax.set_xlim, None),
                    (ax.get_ylim(), ylim, yscale == "log", ax.set_ylim, fitted_range(ax))):
                if now != old:
                    setter(sticky(now, old, log=log, data=data))

    def _mark_animated(self):
        for ax in self.fig.axes:                 # a legend may have moved out of its axes
            if ax.get_legend() is not None:
                ax.get_legend().set_animated(False)
        for artist in self._animated():
            artist.set_animated(True)

    def draw(self):
        """After an update: a blit over the kept background, or the whole figure when its layout changed."""
        self._mark_animated()
        if self.sticky_limits:
            self._keep_limits()
        canvas = self.fig.canvas
        key = self._layout_key()
        if self._background is None or key != self._key:
            self.full_reason = self._difference(key)
            limits_only = self._limits_only(key)
            alone = self._draw_axes_only(key) if limits_only else "cannot"
            if alone == "drawn":
                self.full_reason += " (only those axes drawn)"
                self.axes_draws += 1
                return
            if not (limits_only and alone == "cannot" and self._draw_in_layout()):
                canvas.draw()                   # background, then _on_draw, then one frame sent
            self.full_draws += 1
        else:
            canvas.restore_region(self._background)
            self._draw_animated()
            canvas.blit(self.fig.bbox)          # one frame: the whole picture (see _fast_canvas)
            self.blits += 1

    def _make_canvas(self):
        from ipympl.backend_nbagg import FigureManager

        Canvas = _fast_canvas()

        width_in = self.fig.get_figwidth()
        if width_in * self.fig.dpi > self.max_width_px:      # a canvas does not shrink to fit
            self.fig.set_dpi(self.max_width_px / width_in)   # the output area as an image does
        self._leave_room()
        canvas = Canvas(self.fig)
        with warnings.catch_warnings():   # ipympl 0.9-0.10's toolbar calls traitlets the old way
            warnings.filterwarnings("ignore", category=DeprecationWarning, module="traitlets")
            warnings.filterwarnings("ignore", message="Passing unrecognized arguments", category=DeprecationWarning)
            manager = FigureManager(canvas, 0)
        manager.resize(*self.fig.bbox.size)     # the page's canvas gets the figure's size
        canvas.header_visible = False
        canvas.footer_visible = False
        canvas.toolbar_visible = False
        canvas.resizable = False
        self.draw_cid = canvas.mpl_connect("draw_event", self._on_draw)
        return canvas

    def _leave_room(self):
        """Keep :attr:`left_room_px` free at the left of a constrained layout (see there)."""
        engine = self.fig.get_layout_engine()
        if not isinstance(engine, ConstrainedLayoutEngine):
            return
        x0, y0, w, h = engine.get()["rect"]
        room = self.left_room_px / (self.fig.get_figwidth() * self.fig.dpi)
        if x0 < room:
            engine.set(rect=(room, y0, w - (room - x0), h))

    def first_frame(self):
        """Draw the figure once without sending a frame, and give the canvas that picture.

        ipympl shows the canvas's ``_data_url`` (a PNG) until the page asks for frames,
        and an embedded copy (a notebook executed with its widget state saved) keeps
        it: so the figure is there before the first frame and where no kernel is live.
        From then on frames are sent as they are drawn and the picture is not kept up.
        """
        canvas = self.canvas
        prepare()                               # the encoder of the frames to come (compiled once)
        self._mark_animated()
        FigureCanvasAgg.draw(canvas)            # the Agg drawing alone (no frame): _on_draw runs
        self.full_draws += 1
        png = self.png()
        canvas._data_url = "data:image/png;base64," + base64.b64encode(png).decode("ascii")
        canvas.syncing_data_url = False
        return png

    def png(self):
        """The canvas's pixels as drawn last, as PNG bytes."""
        return png_bytes(np.asarray(self.fig.canvas.buffer_rgba()))


_CANVAS = None


def _fast_canvas():
    """ipympl's canvas widget, sending its frames as :mod:`ctlib.course.png` writes them (made once)."""
    global _CANVAS
    if _CANVAS is None:
        from ipympl.backend_nbagg import Canvas

        class FastCanvas(Canvas):
            """ipympl's ``Canvas`` that sends every frame whole, encoded by :func:`~ctlib.course.png.frame_png`.

            matplotlib's ``get_diff_image`` (webagg) sends, after a blit, only the pixels that
            changed.  But ipympl's page shows a frame by loading it as an image, and a frame
            that arrives while the one before is still loading replaces it: a lost difference
            leaves pixels of an older picture on the page (seen in Chromium: 1-7 of 150
            frames lost while a test moved 4.2's sliders, and thousands of stale pixels).  A
            whole frame makes the one before it irrelevant, so the newest frame always wins.
            """

            def get_diff_image(self):
                if not self._png_is_old:
                    return None
                pixels = np.asarray(self.get_renderer().buffer_rgba())
                self.set_image_mode("full")
                self._last_buff = pixels.view(np.uint32).squeeze(2)   # (read by ipympl's own data URL)
                self._force_full = self._png_is_old = False
                return frame_png(pixels)

        _CANVAS = FastCanvas
    return _CANVAS
