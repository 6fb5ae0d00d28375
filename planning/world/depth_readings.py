"""A depth view's readings as the perceived world's build reads them (:mod:`kejia_arm.planning.world.perceived`):
:func:`smooth_depth`, the edge-keeping 3 x 3 smoothing of a depth image, and :class:`_Readings`, the same smoothing
made only at the pixels a build reads (kept with the view, shared by the builds and grids that read it)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from kejia_arm.planning.world import _perceived

if TYPE_CHECKING:
    from kejia_arm.planning.world.perceived import DepthView

#: Readings farther apart than this (m) are not averaged by :func:`smooth_depth` (about three times the
#: simulated sensor's axial noise at 0.75 m, ~1.4 mm).
SMOOTH_GATE = 0.005


def neighbour_readings(
    depth: NDArray[np.float64], gate: float
) -> tuple[NDArray[np.float64], NDArray[np.bool_], list[tuple[int, int, NDArray[np.float64], NDArray[np.bool_]]]]:
    """The image as floats, which pixels hold a reading (finite, > 0), and for each offset ``(dr, dc)`` of the 3 x 3
    window (row by row, the centre ``(1, 1)`` included) the neighbour's reading at every pixel (0 past the border
    and where it has none) and whether it is a reading within ``gate`` (m) of the pixel's own."""
    z = np.asarray(depth, dtype=float)
    ok = np.isfinite(z) & (z > 0)
    h, w = z.shape
    pad = np.zeros((h + 2, w + 2))
    np.copyto(pad[1:-1, 1:-1], z, where=ok)  # zz: the readings, 0 where none
    okp = np.zeros((h + 2, w + 2), dtype=bool)
    okp[1:-1, 1:-1] = ok
    # whether two readings lie within the gate is the same seen from either: |a - b| is |b - a| bit for bit, so each
    # of the four offsets (dr, dc) = (1, 2), (2, 0), (2, 1), (2, 2) gives its opposite too (one difference a pair of
    # pixels), made in place in one buffer
    use: dict[tuple[int, int], NDArray[np.bool_]] = {(1, 1): ok & (0.0 <= gate)}
    buf = np.empty((h + 1, w + 2))
    close = np.empty((h + 1, w + 2), dtype=bool)
    for a, b in ((0, 1), (1, -1), (1, 0), (1, 1)):
        # padded positions q (rows r0.., cols c0..) of both the pixels and their neighbours at -(a, b); each
        # compared with its neighbour q + (a, b)
        r0, c0 = 1 - a, min(1, 1 - b)
        nr, nc = h + 1 - r0, max(w, w - b) + 1 - c0
        d, c = buf[:nr, :nc], close[:nr, :nc]
        np.subtract(pad[r0 + a : r0 + a + nr, c0 + b : c0 + b + nc], pad[r0 : r0 + nr, c0 : c0 + nc], out=d)
        np.abs(d, out=d)
        np.less_equal(d, gate, out=c)
        # the pixel p's neighbour at (a, b): q = p + 1; at -(a, b): q = p + 1 - (a, b)
        use[(1 + a, 1 + b)] = okp[1 + a : 1 + a + h, 1 + b : 1 + b + w] & c[1 - r0 : 1 - r0 + h, 1 - c0 : 1 - c0 + w]
        use[(1 - a, 1 - b)] = (okp[1 - a : 1 - a + h, 1 - b : 1 - b + w]
                               & c[1 - a - r0 : 1 - a - r0 + h, 1 - b - c0 : 1 - b - c0 + w])
    out = [(dr, dc, pad[dr : dr + h, dc : dc + w], use[(dr, dc)]) for dr in range(3) for dc in range(3)]
    return z, ok, out


def smooth_depth(depth: NDArray[np.float64], gate: float) -> NDArray[np.float64]:
    """Each valid reading (finite, > 0) replaced by the mean of the valid readings of its 3 x 3 neighbourhood
    that lie within ``gate`` (m) of it: the axial noise of a surface's readings falls about threefold, and a
    reading is never averaged with one across a depth step larger than ``gate`` (an edge stays where it was
    read, its points moved along their rays by less than ``gate``). Pixels without a reading stay without.
    (The build smooths only the pixels it reads, by the same sums: :class:`_Readings`.)"""
    z, ok, window = neighbour_readings(depth, gate)
    total = np.zeros(z.shape)
    count = np.zeros(z.shape)
    for _, _, n, use in window:
        total += np.where(use, n, 0.0)
        count += use
    return np.where(ok, total / np.maximum(count, 1.0), z)


class _Readings:
    """One view's depth as the build reads it, made only where it is read: which pixels hold a reading (the raw
    image's; smoothing keeps them), and the depth at a pixel - :func:`smooth_depth`'s value at it, computed the
    first time it is asked for by the same operations in the same order (so the same number as the whole image's
    smoothing), or the raw reading without smoothing (``gate`` 0). Kept with the view (one per gate): the grids
    of a build and the later builds from the same views share it."""

    def __init__(self, view: DepthView, gate: float) -> None:
        self.view, self.gate = view, gate
        z = view.depth
        self.valid = np.isfinite(z) & (z > 0)
        self._z = z
        # the image and its validity as the compiled smoothing reads them (C order, a byte a pixel)
        self._zc, self._okc = np.ascontiguousarray(z, dtype=np.float64), np.ascontiguousarray(self.valid)
        # the largest reading, without gathering the readings first (a maximum is exact: the same number)
        self._raw_max = float(np.max(z, where=self.valid, initial=-np.inf)) if self.valid.any() else None
        if gate > 0:
            self._out = np.empty(z.shape)
            self._done = np.zeros(z.shape, dtype=bool)

    @classmethod
    def of(cls, view: DepthView, gate: float) -> _Readings:
        key = f"_readings_{gate!r}"
        got = view.__dict__.get(key)
        if got is None:
            got = view.__dict__[key] = cls(view, gate)
        return got

    def depth_at(self, rows: NDArray[np.int64], cols: NDArray[np.int64]) -> NDArray[np.float64]:
        """The (smoothed) depth at pixels (rows, cols), each inside the image."""
        if self.gate <= 0:
            return self._z[rows, cols]
        todo = ~self._done[rows, cols]
        if todo.any():
            r, c = rows[todo], cols[todo]
            self._out[r, c] = self._smooth_pixels(r, c)
            self._done[r, c] = True
        return self._out[rows, cols]

    def _smooth_pixels(self, r: NDArray[np.int64], c: NDArray[np.int64]) -> NDArray[np.float64]:
        """smooth_depth's value at pixels (r, c), by the compiled sums (``_perceived.smooth_at``: smooth_depth's
        operations in its order, the same numbers)."""
        out = np.empty(r.shape[0])
        h, w = self._zc.shape
        _perceived.smooth_at(self._zc, self._okc, h, w, np.ascontiguousarray(r, dtype=np.int64),
                         np.ascontiguousarray(c, dtype=np.int64), float(self.gate), out)
        return out

    def smooth_lattice(self, stride: int, window: tuple[int, int, int, int] | None = None) -> None:
        """Smooth every ``stride``-th row and column (of the ``window``, as :meth:`lattice`) at once, by slices."""
        if self.gate <= 0:
            return
        h, w = self._z.shape
        r0, r1, c0, c1 = window if window is not None else (0, h - 1, 0, w - 1)
        a, b = -(-r0 // stride) * stride, -(-c0 // stride) * stride  # the first lattice row and column
        if a > r1 or b > c1 or self._done[a : r1 + 1 : stride, b : c1 + 1 : stride].all():
            return
        ra, ca = (r1 - a) // stride * stride + a, (c1 - b) // stride * stride + b  # the last ones
        rr, cc = np.meshgrid(np.arange(a, ra + 1, stride, dtype=np.int64), np.arange(b, ca + 1, stride, dtype=np.int64),
                             indexing="ij")
        lat = (slice(a, ra + 1, stride), slice(b, ca + 1, stride))
        self._out[lat] = self._smooth_pixels(rr.ravel(), cc.ravel()).reshape(rr.shape)
        self._done[lat] = True

    def farthest(self, cap: float) -> float | None:
        """The farthest (smoothed) reading, or ``cap`` if that is nearer (None without a reading). A smoothed
        reading is a mean of raw ones within the gate of it, so the farthest lies within the gate under the raw
        farthest: where that is still beyond ``cap`` by two gates, no pixel needs smoothing to know it. Otherwise only
        the pixels read within two gates of the raw farthest are smoothed: the smoothed reading at the raw farthest
        pixel is at least a gate under it, and no pixel read farther than two gates under it can come higher (its
        smoothed reading stays within a gate of its own), so the farthest is among them."""
        raw = self._raw_max
        if raw is None:
            return None
        if self.gate <= 0 or raw - 2.0 * self.gate >= cap:
            return min(raw, cap)
        rows, cols = np.nonzero(self.valid & (self._z >= raw - 2.0 * self.gate - 1e-9))  # (a nanometre for rounding)
        return min(float(self.depth_at(rows, cols).max()), cap)

    def lattice(
        self, stride: int, window: tuple[int, int, int, int] | None = None
    ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
        """The pixels with a reading on every ``stride``-th row and column (row-major, as
        :meth:`DepthView.points`), only those in ``window`` (first row, last row, first column, last column)
        if given, and their (smoothed) depths."""
        self.smooth_lattice(stride, window)
        if window is None:
            rows, cols = np.nonzero(self.valid[::stride, ::stride])
            rows, cols = rows * stride, cols * stride
        else:
            r0, r1, c0, c1 = window
            a, b = -(-r0 // stride), -(-c0 // stride)  # the first lattice row and column in the window
            rows, cols = np.nonzero(self.valid[a * stride : r1 + 1 : stride, b * stride : c1 + 1 : stride])
            rows, cols = (rows + a) * stride, (cols + b) * stride
        return rows, cols, self.depth_at(rows, cols)

    def pixel_points(
        self, rows: NDArray[np.int64], cols: NDArray[np.int64], zz: NDArray[np.float64] | None = None
    ) -> NDArray[np.float64]:
        """The points (n, 3) in W of pixels (rows, cols) with a reading, at depths ``zz`` (default: read here);
        the arithmetic of :meth:`DepthView.pixel_points`."""
        K, X = self.view.camera, self.view.X_WC
        zz = self.depth_at(rows, cols) if zz is None else zz
        p_C = np.column_stack([(cols + 0.5 - K.cx) / K.fx * zz, (rows + 0.5 - K.cy) / K.fy * zz, zz])
        return p_C @ X[:3, :3].T + X[:3, 3]
