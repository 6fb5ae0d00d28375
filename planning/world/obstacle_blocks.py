"""A scene's obstacles with thousands of axis-aligned boxes among them, the boxes kept as arrays.

A perceived world (:mod:`kejia_arm.planning.world.perceived`) turns one view into two or three thousand box
obstacles. Made one by one, as :class:`~kejia_arm.planning.world.scene.Obstacle` objects, and then once more as the
collision model's entries, those boxes cost more than the rest of the view's build. :class:`BoxBlock` keeps such
boxes as two arrays, their centres and sizes, and :class:`Obstacles` is the scene's obstacle sequence made of single
obstacles and blocks, in order. It reads like the tuple it stands for: ``len``, indexing, iteration and ``+`` with a
tuple or another sequence. The collision model and the broad phase read a block's arrays directly. Anything else
that asks for a block's obstacles gets them made (:func:`~kejia_arm.planning.world.scene.boxes_at`: ``Obstacle``
``{prefix}_{k}``, a ``Box`` of its size at its centre, axis-aligned in W; one alone when asked for by index, all of
them when walked through) and kept.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kejia_arm.errors import InputError
from kejia_arm.planning.world.scene import Obstacle, boxes_at


class BoxBlock:
    """Axis-aligned box obstacles ``{prefix}_0`` .. ``{prefix}_{n-1}`` with centres in W and sizes ((n, 3) each, m)
    and one colour, kept as arrays (read-only copies); their :class:`Obstacle` objects are made when first asked for
    (:meth:`obstacles`: :func:`~kejia_arm.planning.world.scene.boxes_at`, the same numbers)."""

    __slots__ = ("prefix", "centres", "sizes", "color", "_made", "_single")

    def __init__(
        self, prefix: str, centres: ArrayLike, sizes: ArrayLike, color: tuple[float, float, float, float]
    ):
        c = np.array(centres, dtype=np.float64, copy=True)
        z = np.array(sizes, dtype=np.float64, copy=True)
        if c.ndim != 2 or c.shape[1:] != (3,) or z.shape != c.shape:
            raise InputError(f"box block {prefix!r}: centres and sizes must be two (n, 3) arrays, got {c.shape} and "
                             f"{z.shape}")
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(z))):
            raise InputError(f"box block {prefix!r}: centres and sizes must be finite")
        if np.any(z < 0.0):
            raise InputError(f"box block {prefix!r}: a box's size is negative")
        if len(color) != 4 or not all(math.isfinite(v) and 0.0 <= v <= 1.0 for v in color):
            raise InputError(f"box block {prefix!r}: colour must be 4 numbers in [0, 1], got {color!r}")
        c.flags.writeable = False
        z.flags.writeable = False
        self.prefix, self.centres, self.sizes = str(prefix), c, z
        self.color: tuple[float, float, float, float] = color
        self._made: tuple[Obstacle, ...] | None = None
        self._single: dict[int, Obstacle] = {}  # obstacles asked for one by one before the block was made

    @classmethod
    def from_corners(
        cls, prefix: str, lo: NDArray[np.float64], hi: NDArray[np.float64], color: tuple[float, float, float, float]
    ) -> BoxBlock:
        """The boxes with corners ``lo``, ``hi`` (n, 3) in W: centres ``(lo + hi) / 2``, sizes ``hi - lo`` (the numbers
        :func:`~kejia_arm.planning.world.scene.axis_aligned_boxes` makes of them)."""
        lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
        if lo.shape != hi.shape:
            raise InputError(f"box block {prefix!r}: corners of shapes {lo.shape} and {hi.shape}")
        return cls(prefix, (lo + hi) / 2, hi - lo, color)

    def __len__(self) -> int:
        return int(self.centres.shape[0])

    def __repr__(self) -> str:
        return f"BoxBlock({self.prefix!r}, {len(self)} boxes)"

    def __getstate__(self) -> tuple[str, NDArray[np.float64], NDArray[np.float64], tuple[float, ...]]:
        return self.prefix, self.centres, self.sizes, self.color  # the obstacles are made again when asked for

    def __setstate__(self, state: tuple[str, NDArray[np.float64], NDArray[np.float64], tuple[float, ...]]) -> None:
        self.prefix, self.centres, self.sizes, self.color = state  # type: ignore[assignment]
        self._made, self._single = None, {}

    def obstacles(self) -> tuple[Obstacle, ...]:
        """The block's obstacles, made on the first call and kept (those already asked for one by one, the same
        objects)."""
        if self._made is None:
            made = boxes_at(self.prefix, self.centres, self.sizes, self.color)
            if self._single:
                made = tuple(self._single.get(k, o) for k, o in enumerate(made))
            self._made = made
        return self._made

    def obstacle(self, k: int) -> Obstacle:
        """The box ``k``'s obstacle (0 <= k < n), made alone if the block is not (and kept)."""
        if not 0 <= k < len(self):
            raise IndexError(f"box {k} out of range for the {len(self)} boxes of block {self.prefix!r}")
        if self._made is not None:
            return self._made[k]
        got = self._single.get(k)
        if got is None:
            got = self._single[k] = boxes_at(self.prefix, self.centres[k : k + 1], self.sizes[k : k + 1],
                                             self.color, first=k)[0]
        return got

    def half_sizes(self) -> NDArray[np.float64]:
        """Half of each box's size (n, 3): half its obstacle's ``Box.size``, the same numbers."""
        return self.sizes / 2

    def bounds(self) -> NDArray[np.float64]:
        """Each box's broad-phase bound (n, 4): its centre and the radius of the sphere round it that holds the box
        (its obstacle's ``bound``; the radius here from numpy's norm, not ``math.hypot``: equal within an ulp)."""
        out = np.empty((len(self), 4))
        out[:, :3] = self.centres
        out[:, 3] = np.linalg.norm(self.sizes, axis=1) / 2
        return out

    def grown(self, margin: float) -> BoxBlock:
        """The same boxes grown by ``margin`` (m) on every side: each size plus twice the margin, as
        :func:`~kejia_arm.planning.world.scene.grown_shape` grows a box, about the same centre."""
        return BoxBlock(self.prefix, self.centres, self.sizes + 2 * margin, self.color)


_Part = tuple[Obstacle, ...] | BoxBlock


class Obstacles(Sequence[Obstacle]):
    """A scene's obstacles, in order: single :class:`Obstacle` objects and :class:`BoxBlock` s (each standing for
    its boxes' obstacles, in their order). Built from any mix of obstacles, blocks, tuples of obstacles and other
    :class:`Obstacles`; empty blocks are dropped. Immutable, like the tuple it stands for."""

    __slots__ = ("_parts", "_starts", "_n")

    def __init__(self, *parts: Obstacle | BoxBlock | Iterable[Obstacle]):
        out: list[_Part] = []
        singles: list[Obstacle] = []

        def flush() -> None:
            if singles:
                out.append(tuple(singles))
                singles.clear()

        for p in parts:
            if isinstance(p, Obstacle):
                singles.append(p)
            elif isinstance(p, BoxBlock):
                if len(p):
                    flush()
                    out.append(p)
            elif isinstance(p, Obstacles):
                for q in p._parts:
                    if isinstance(q, BoxBlock):
                        flush()
                        out.append(q)
                    else:
                        singles.extend(q)
            else:
                if not isinstance(p, Iterable) or isinstance(p, (str, bytes)):
                    raise InputError(f"an obstacle sequence is made of obstacles, box blocks and sequences of "
                                     f"obstacles, got {type(p).__name__}")
                for o in p:
                    if not isinstance(o, Obstacle):
                        raise InputError(f"an obstacle sequence holds obstacles, got {type(o).__name__}")
                    singles.append(o)
        flush()
        self._parts: tuple[_Part, ...] = tuple(out)
        starts, n = [], 0
        for q in self._parts:
            starts.append(n)
            n += len(q)
        self._starts: list[int] = starts
        self._n: int = n

    # ---- the sequence
    def __len__(self) -> int:
        return self._n

    @overload
    def __getitem__(self, i: int) -> Obstacle: ...

    @overload
    def __getitem__(self, i: slice) -> tuple[Obstacle, ...]: ...

    def __getitem__(self, i: int | slice) -> Obstacle | tuple[Obstacle, ...]:
        if isinstance(i, slice):
            return tuple(self)[i]
        k = int(i)
        if k < 0:
            k += self._n
        if not 0 <= k < self._n:
            raise IndexError(f"obstacle index {i} out of range for {self._n} obstacles")
        j = bisect.bisect_right(self._starts, k) - 1
        part = self._parts[j]
        return part.obstacle(k - self._starts[j]) if isinstance(part, BoxBlock) else part[k - self._starts[j]]

    def singles(self) -> Iterator[Obstacle]:
        """The single obstacles, in order, without the box blocks' (which are never a support, a board or a
        modelled obstacle)."""
        for part in self._parts:
            if not isinstance(part, BoxBlock):
                yield from part

    def __iter__(self) -> Iterator[Obstacle]:
        for part in self._parts:
            yield from (part.obstacles() if isinstance(part, BoxBlock) else part)

    def __add__(self, other: object) -> Obstacles:
        if isinstance(other, (tuple, Obstacles)):
            return Obstacles(self, other)
        return NotImplemented

    def __radd__(self, other: object) -> Obstacles:
        if isinstance(other, tuple):
            return Obstacles(other, self)
        return NotImplemented

    def __repr__(self) -> str:
        boxes = sum(len(p) for p in self._parts if isinstance(p, BoxBlock))
        return f"Obstacles({self._n} obstacles, {boxes} of them in box blocks)"

    def __getstate__(self) -> tuple[_Part, ...]:
        return self._parts

    def __setstate__(self, parts: tuple[_Part, ...]) -> None:
        self.__init__(*parts)  # type: ignore[misc]

    # ---- what the fast paths read
    def parts(self) -> list[tuple[int, _Part]]:
        """Each part with the index of its first obstacle: ``(start, tuple of obstacles | BoxBlock)``."""
        return list(zip(self._starts, self._parts, strict=True))

    def blocks(self) -> list[tuple[int, BoxBlock]]:
        """The box blocks with the index of each one's first obstacle."""
        return [(s, p) for s, p in zip(self._starts, self._parts, strict=True) if isinstance(p, BoxBlock)]

    def bounds(self) -> NDArray[np.float64]:
        """Every obstacle's broad-phase bound (E, 4), in order: a single obstacle's ``bound``, a block's
        :meth:`BoxBlock.bounds`."""
        rows = [p.bounds() if isinstance(p, BoxBlock) else np.array([o.bound for o in p], dtype=np.float64)
                for p in self._parts]
        return np.concatenate(rows).reshape(-1, 4) if rows else np.zeros((0, 4))


def obstacle_parts(obstacles: Sequence[Obstacle]) -> list[tuple[int, _Part]]:
    """``obstacles`` as parts (:meth:`Obstacles.parts`): a tuple (or any other sequence) is one part of singles."""
    if isinstance(obstacles, Obstacles):
        return obstacles.parts()
    return [(0, tuple(obstacles))] if len(obstacles) else []


def parts_at(obstacles: Sequence[Obstacle], indices: Sequence[int]) -> list[tuple[_Part, NDArray[np.int64]]]:
    """The parts of ``obstacles`` (:func:`obstacle_parts`) that hold some of ``indices`` (positions in the whole
    sequence, ascending), each with those positions within it, in order."""
    ix = np.asarray(indices, dtype=np.int64)
    out = []
    for start, part in obstacle_parts(obstacles):
        mine = ix[(ix >= start) & (ix < start + len(part))] - start
        if mine.size:
            out.append((part, mine))
    return out


def obstacle_name(part: _Part, k: int) -> str:
    """The name of a part's obstacle ``k``: a block's without making its obstacle."""
    return f"{part.prefix}_{k}" if isinstance(part, BoxBlock) else part[k].name


def map_obstacles(
    obstacles: Sequence[Obstacle], single: Callable[[Obstacle], Obstacle],
    block: Callable[[BoxBlock], BoxBlock] = lambda b: b,
) -> Obstacles:
    """``obstacles`` with ``single`` applied to each single obstacle and ``block`` to each box block (kept as it is by
    default), in order: a block's boxes stay arrays."""
    return Obstacles(*[block(p) if isinstance(p, BoxBlock) else tuple(single(o) for o in p)
                       for _, p in obstacle_parts(obstacles)])
