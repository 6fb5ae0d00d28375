"""The collision model's environment: an entry for every obstacle and object the arm is checked against, in order,
with thousands of axis-aligned boxes kept as arrays.

:class:`EnvEntry` is one environment object: its shape and pose, its culling shape and its FCL objects (made when
first asked for). A perceived world's boxes (a :class:`~kejia_arm.planning.world.obstacle_blocks.BoxBlock` of the
scene) come in as an :class:`EnvBlock` instead: the boxes' centres and half sizes in two arrays, from which the
compiled kernel's tables are made directly (:meth:`Environment.arrays`); a box's own entry is made only when a path
asks for it by index or walks the environment (FCL's narrow phase for a pair the kernel leaves open, contact names,
distances, the numpy culling), and is kept. :class:`Environment` is the ordered sequence of both kinds, with the
edits the model makes (append an object, take one out by name, put it back where it was).
"""

from __future__ import annotations

import bisect
import itertools
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import overload

import fcl
import numpy as np
from numpy.typing import NDArray

from kejia_arm.planning.collision.fcl_geometry import fcl_geometry, fcl_transform
from kejia_arm.planning.world.obstacle_blocks import BoxBlock
from kejia_arm.planning.world.scene import Box, Shape, pose, translations

#: the entries' (and blocks') identities, for the model's cache keys
ENV_IDS = itertools.count()
#: the centre offset of a box's culling shape (none), shared by the environment entries of many boxes: read only
NO_OFFSET = np.zeros(3)
NO_OFFSET.flags.writeable = False


@dataclass(slots=True)
class EnvEntry:
    """One environment object (an obstacle or a graspable object): its shape and pose in W, its culling shape's kind,
    half sizes and centre offset, and its FCL objects (made when first asked for). With slots: thousands of boxes
    make one object each (no instance dict), which the garbage collector then tracks once."""

    name: str
    shape: Shape
    X_WG: NDArray[np.float64]
    kind: int
    half: NDArray[np.float64]
    off: NDArray[np.float64]  # centre of the culling shape in the geometry frame
    mesh: bool = False  # taken by its bounds: the compiled filter only clears with it
    uid: int = field(default_factory=lambda: next(ENV_IDS))  # identity for the constants' cache
    _geom: fcl.CollisionGeometry | None = None
    _obj: fcl.CollisionObject | None = None

    @property
    def X_CW(self) -> NDArray[np.float64]:
        """W in the frame of the culling shape (the geometry frame shifted by its centre)."""
        X_WC = self.X_WG @ pose(self.off) if self.off.any() else self.X_WG
        out = np.eye(4)
        out[:3, :3] = X_WC[:3, :3].T
        out[:3, 3] = -(out[:3, :3] @ X_WC[:3, 3])
        return out

    @property
    def geom(self) -> fcl.CollisionGeometry:
        """The FCL geometry (kept: FCL contacts name the geometry, not the object), made when first asked for:
        an obstacle out of the arm's reach never is, by the fast paths."""
        if self._geom is None:
            self._geom = fcl_geometry(self.shape)
        return self._geom

    @property
    def obj(self) -> fcl.CollisionObject:
        if self._obj is None:
            self._obj = fcl.CollisionObject(self.geom, fcl_transform(self.X_WG))
        return self._obj


class EnvBlock:
    """The boxes ``index`` (ascending) of a scene's :class:`BoxBlock` in the environment, as arrays: centres and
    half sizes (m, 3); entry ``j`` (the box ``index[j]``, named as its obstacle ``{prefix}_{index[j]}``) is made
    when first asked for, with what ``CollisionModel`` makes of that box obstacle (culling kind 0, half its size,
    no offset, its pose the translation to its centre)."""

    __slots__ = ("block", "index", "centres", "halves", "uid", "_made")

    def __init__(self, block: BoxBlock, index: NDArray[np.int64]):
        self.block = block
        self.index = np.asarray(index, dtype=np.int64)
        self.centres = block.centres[self.index]
        self.halves = block.half_sizes()[self.index]
        self.uid = next(ENV_IDS)  # the block's identity in the model's cache keys (its entries' are not used)
        self._made: dict[int, EnvEntry] = {}

    def __len__(self) -> int:
        return int(self.index.size)

    def names(self) -> list[str]:
        p = self.block.prefix
        return [f"{p}_{k}" for k in self.index.tolist()]

    def find(self, name: str) -> int | None:
        """The position of the box named ``name`` in this block, or None."""
        p = self.block.prefix + "_"
        tail = name[len(p) :]
        # a box's name ends in its index as str() writes it: ASCII digits, no sign, no leading zero
        if not name.startswith(p) or not (tail.isascii() and tail.isdigit()) or tail != str(int(tail)):
            return None
        k = int(tail)
        j = int(np.searchsorted(self.index, k))
        return j if j < self.index.size and int(self.index[j]) == k else None

    def entry(self, j: int) -> EnvEntry:
        e = self._made.get(j)
        if e is None:
            k = int(self.index[j])
            size = self.block.sizes[k].tolist()
            e = self._made[j] = EnvEntry(f"{self.block.prefix}_{k}", Box((size[0], size[1], size[2])),
                                         translations(self.centres[j : j + 1])[0], 0, self.halves[j], NO_OFFSET,
                                         False)
        return e

    def part(self, a: int, b: int) -> EnvBlock:
        """Its boxes ``a`` .. ``b - 1`` as a new block (its own identity) that keeps the entries already made."""
        out = EnvBlock(self.block, self.index[a:b])
        out._made = {i - a: e for i, e in self._made.items() if a <= i < b}
        return out

    def without(self, j: int) -> list[EnvBlock]:
        """This block with its box ``j`` left out: the blocks before and after it, the non-empty ones."""
        return [b for b in (self.part(0, j), self.part(j + 1, len(self))) if len(b)]


_Seg = list[EnvEntry] | EnvBlock


class Environment(Sequence[EnvEntry]):
    """The environment's entries in order: runs of :class:`EnvEntry` and :class:`EnvBlock` s. Reads as a list of
    entries (``len``, ``env[k]``, iteration: a block's entries are made as they are reached); :meth:`key` names its
    contents for the model's caches; :meth:`arrays` gives every entry's culling numbers in one pass."""

    __slots__ = ("_segs", "_starts", "_n")

    def __init__(self) -> None:
        self._segs: list[_Seg] = []
        self._starts: list[int] = []
        self._n = 0

    def _reindex(self) -> None:
        self._segs = [s for s in self._segs if len(s)]
        merged: list[_Seg] = []
        for s in self._segs:  # neighbouring runs of entries are one run
            if isinstance(s, list) and merged and isinstance(merged[-1], list):
                merged[-1].extend(s)
            else:
                merged.append(s)
        self._segs = merged
        self._starts, n = [], 0
        for s in merged:
            self._starts.append(n)
            n += len(s)
        self._n = n

    # ---- reading
    def __len__(self) -> int:
        return self._n

    def __bool__(self) -> bool:
        return self._n > 0

    def _locate(self, k: int) -> tuple[int, int]:
        if not 0 <= k < self._n:
            raise IndexError(f"environment index {k} out of range for {self._n} entries")
        i = bisect.bisect_right(self._starts, k) - 1
        return i, k - self._starts[i]

    @overload
    def __getitem__(self, k: int) -> EnvEntry: ...

    @overload
    def __getitem__(self, k: slice) -> list[EnvEntry]: ...

    def __getitem__(self, k: int | slice) -> EnvEntry | list[EnvEntry]:
        if isinstance(k, slice):
            return list(self)[k]
        i, j = self._locate(int(k) + self._n if k < 0 else int(k))
        s = self._segs[i]
        return s.entry(j) if isinstance(s, EnvBlock) else s[j]

    def __iter__(self) -> Iterator[EnvEntry]:
        for s in self._segs:
            if isinstance(s, EnvBlock):
                yield from (s.entry(j) for j in range(len(s)))
            else:
                yield from list(s)

    def has_blocks(self) -> bool:
        return any(isinstance(s, EnvBlock) for s in self._segs)

    def names(self) -> list[str]:
        out: list[str] = []
        for s in self._segs:
            out += s.names() if isinstance(s, EnvBlock) else [e.name for e in s]
        return out

    def position(self, name: str) -> int | None:
        """The position of the first entry named ``name``, or None."""
        for start, s in zip(self._starts, self._segs, strict=True):
            if isinstance(s, EnvBlock):
                j = s.find(name)
                if j is not None:
                    return start + j
            else:
                for j, e in enumerate(s):
                    if e.name == name:
                        return start + j
        return None

    def key(self) -> tuple[int, ...]:
        """What the environment holds, for cache keys: each entry's uid, a block's own uid for all of its entries
        (the uids come from one counter, so a block's never equals an entry's)."""
        out: list[int] = []
        for s in self._segs:
            if isinstance(s, EnvBlock):
                out.append(s.uid)
            else:
                out.extend(e.uid for e in s)
        return tuple(out)

    def arrays(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64], NDArray[np.float64],
                              NDArray[np.bool_]]:
        """Every entry's pose ``X_WG`` (E, 4, 4), culling offset (E, 3), kind (E,), half sizes (E, 3) and mesh flag
        (E,), in order: a block's from its arrays, without making its entries."""
        X, off, kind, half, mesh = [], [], [], [], []
        for s in self._segs:
            if isinstance(s, EnvBlock):
                m = len(s)
                X.append(translations(s.centres))
                off.append(np.zeros((m, 3)))
                kind.append(np.zeros(m, dtype=np.int64))
                half.append(s.halves)
                mesh.append(np.zeros(m, dtype=bool))
            else:
                m = len(s)
                # the equal-shaped arrays joined end to end: np.stack's result, at a third of its cost
                X.append(np.concatenate([e.X_WG for e in s], dtype=np.float64).reshape(m, 4, 4))
                off.append(np.concatenate([e.off for e in s], dtype=np.float64).reshape(m, 3))
                kind.append(np.fromiter((e.kind for e in s), dtype=np.int64, count=m))
                half.append(np.concatenate([e.half for e in s], dtype=np.float64).reshape(m, 3))
                mesh.append(np.fromiter((e.mesh for e in s), dtype=bool, count=m))
        if not X:
            return np.zeros((0, 4, 4)), np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros(0, bool)
        return (np.concatenate(X), np.concatenate(off), np.concatenate(kind), np.concatenate(half),
                np.concatenate(mesh))

    # ---- editing
    def append(self, e: EnvEntry) -> None:
        if self._segs and isinstance(self._segs[-1], list):
            self._segs[-1].append(e)
            self._n += 1
        else:
            self._segs.append([e])
            self._reindex()

    def add_block(self, b: EnvBlock) -> None:
        self._segs.append(b)
        self._reindex()

    def insert(self, k: int, e: EnvEntry) -> None:
        """``e`` put at position ``k`` (at the end if ``k`` is past it), as ``list.insert``; a block that ``k``
        falls inside is parted round it."""
        if k < 0:
            k = max(0, self._n + k)
        if k >= self._n:
            self.append(e)
            return
        i, j = self._locate(k)
        s = self._segs[i]
        if isinstance(s, list):
            s.insert(j, e)
            new: list[_Seg] = [s]
        elif j == 0:
            new = [[e], s]
        else:
            new = [s.part(0, j), [e], s.part(j, len(s))]
        self._segs[i : i + 1] = new
        self._reindex()

    def remove_at(self, k: int) -> None:
        i, j = self._locate(k)
        s = self._segs[i]
        if isinstance(s, list):
            del s[j]
        else:
            self._segs[i : i + 1] = s.without(j)
        self._reindex()

    def remove_named(self, name: str) -> None:
        """Every entry named ``name`` taken out."""
        while (k := self.position(name)) is not None:
            self.remove_at(k)
