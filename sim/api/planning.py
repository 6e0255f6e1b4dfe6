"""SimTwo's A* path planner (``PathFinder.pas`` over ``AStar.pas``): a 128 × 128 grid of
cells, 8-connected, walled round its border; scripts map their world to grid cells themselves.

SimTwo's semantics, kept: steps cost 1 (straight) and √2 (diagonal) in 1/65536 fixed point;
the heuristic table is built once with a weight of 0 and never rebuilt (SetupAStarMap's
``nEucliDistK`` is stored, unused), so the search is Dijkstra's; the open list is a binary heap
whose ties break by SimTwo's rules (a node moves up past an equal parent), so that of
equal-cost paths the one SimTwo's search settles on comes out. A start or
target inside an obstacle moves to the nearest free cell along the eight directions.
``ClearAStarMap`` resets the cells' states, not their costs, as SimTwo's does.
Where SimTwo would read or write outside the grid or its heap, a ScriptError says so.
"""

from __future__ import annotations

import math

import numpy as np

from sim.api.base import APIBase, ScriptError
from sim.api.records import TPoint

SIZE = 128  # AStarGridXSize = AStarGridYSize
VIRGIN, OBSTACLE, CLOSED, OPEN = 0, 1, 2, 3
FIXED = 65536
DIAGONAL = round(math.sqrt(2) * FIXED)
# (dx, dy, cost) in SimTwo's order: E, NE... as its grid's y runs
NEIGHBOURS = ((1, 0, FIXED), (1, -1, DIAGONAL), (0, -1, FIXED), (-1, -1, DIAGONAL),
              (-1, 0, FIXED), (-1, 1, DIAGONAL), (0, 1, FIXED), (1, 1, DIAGONAL))  # fmt: skip
HEAP_SIZE = 2048


class AStarMap:
    """The grid, its cells' costs and parents, and the open list (a binary heap of cells)."""

    def __init__(self) -> None:
        self.state = np.zeros((SIZE, SIZE), dtype=np.uint8)
        self.g = np.zeros((SIZE, SIZE), dtype=np.int64)  # cost from the start, fixed point
        self.parent = np.zeros((SIZE, SIZE), dtype=np.int8)  # index into NEIGHBOURS
        self.heap_index = np.zeros((SIZE, SIZE), dtype=np.int32)
        self.heap: list[tuple[int, int]] = []
        self.start = (0, 0)
        self.target = (0, 0)
        self.weight = 0.0  # SetupAStarMap's nEucliDistK (unused, as in SimTwo)
        self.path: list[tuple[int, int]] = []

    def clear(self) -> None:
        self.state[:] = VIRGIN
        self.state[0, :] = self.state[-1, :] = self.state[:, 0] = self.state[:, -1] = OBSTACLE
        self.heap.clear()

    def block(self, fn: str, x: int, y: int) -> None:
        if not (0 <= x < SIZE and 0 <= y < SIZE):
            raise ScriptError(f"{fn}: cell ({x}, {y}) is outside the {SIZE} × {SIZE} grid")
        self.state[x, y] = OBSTACLE

    # --- the heap, as SimTwo keeps it: cost = G (its H is always 0) -----------------------

    def _swap(self, i: int, j: int) -> None:
        h = self.heap
        h[i], h[j] = h[j], h[i]
        self.heap_index[h[i]] = i
        self.heap_index[h[j]] = j

    def _cost(self, i: int) -> int:
        return int(self.g[self.heap[i]])

    def _promote(self, i: int) -> None:
        if i == 0:
            return
        cost = self._cost(i)
        while i > 0:
            parent = (i - 1) // 2
            if self._cost(parent) < cost:
                return
            self._swap(i, parent)  # ties move up, as in SimTwo
            i = parent

    def _demote(self, i: int) -> None:
        cost = self._cost(i)
        n = len(self.heap)
        while True:
            child = 2 * i + 1
            if child >= n:
                return
            c1 = self._cost(child)
            if child + 1 >= n:
                if cost >= c1:
                    self._swap(i, child)
                return
            c2 = self._cost(child + 1)
            best = i
            if c2 < cost:
                best = child if c1 < c2 else child + 1
            elif c1 < cost:
                best = child
            if best == i:
                return
            self._swap(i, best)
            i = best

    def _push(self, cell: tuple[int, int]) -> None:
        if len(self.heap) >= HEAP_SIZE:
            raise ScriptError(f"CalcAStarPath: more than {HEAP_SIZE} open cells (SimTwo's heap)")
        self.state[cell] = OPEN
        self.heap.append(cell)
        self.heap_index[cell] = len(self.heap) - 1
        self._promote(len(self.heap) - 1)

    def _pop(self) -> tuple[int, int]:
        best, last = self.heap[0], self.heap.pop()
        if self.heap:
            self.heap[0] = last
            self.heap_index[last] = 0
            self._demote(0)
        return best

    # --- the search -------------------------------------------------------------------

    def _free(self, cell: tuple[int, int]) -> tuple[int, int]:
        """`cell`, or the nearest free cell along the eight directions when it is blocked."""
        if self.state[cell] != OBSTACLE:
            return cell
        for i in range(1, SIZE):
            for dx, dy, _ in NEIGHBOURS:
                x, y = cell[0] + dx * i, cell[1] + dy * i
                if 0 <= x < SIZE and 0 <= y < SIZE and self.state[x, y] != OBSTACLE:
                    return (x, y)
        return cell

    def solve(self) -> None:
        for name, cell in (("start", self.start), ("target", self.target)):
            if not (0 <= cell[0] < SIZE and 0 <= cell[1] < SIZE):
                raise ScriptError(f"CalcAStarPath: the {name} {cell} is outside the grid")
        self.start, self.target = self._free(self.start), self._free(self.target)
        self._push(self.start)
        while True:
            cx, cy = self._pop()
            self.state[cx, cy] = CLOSED
            for k, (dx, dy, step) in enumerate(NEIGHBOURS):
                cell = (cx + dx, cy + dy)
                if not (0 <= cell[0] < SIZE and 0 <= cell[1] < SIZE):
                    continue  # only a start or target on the border wall gets here
                state = self.state[cell]
                g = int(self.g[cx, cy]) + step
                if state == VIRGIN:
                    self.parent[cell], self.g[cell] = k, g
                    self._push(cell)
                elif state == OPEN and g < self.g[cell]:
                    self.g[cell], self.parent[cell] = g, k
                    self._promote(int(self.heap_index[cell]))
            if self.state[self.target] == CLOSED or not self.heap:
                break
        self.path = self._trace()

    def _trace(self) -> list[tuple[int, int]]:
        """Start to target by the parents; empty when the target was not reached."""
        if self.state[self.target] != CLOSED:
            return []
        cell, out = self.target, [self.target]
        while cell != self.start:
            dx, dy, _ = NEIGHBOURS[int(self.parent[cell])]
            cell = (cell[0] - dx, cell[1] - dy)
            out.append(cell)
        return out[::-1]


class PlanningAPI(APIBase):
    """The A* functions, on one map per API (SimTwo has one per program)."""

    def _setup_planning(self) -> None:
        self.astar = AStarMap()

    def ClearAStarMap(self) -> None:
        """Free every cell but the border wall; empty the open list."""
        self.astar.clear()

    def SetupAStarMap(self, xi: int, yi: int, xt: int, yt: int, nEucliDistK: float) -> None:
        """The start (xi, yi) and target (xt, yt) cells; nEucliDistK is kept, unused."""
        self.astar.start, self.astar.target = (xi, yi), (xt, yt)
        self.astar.weight = nEucliDistK

    def AddAStarObstacleCircle(self, xc: float, yc: float, r: float) -> None:
        """Block the cells of a disc of radius r (cells) about (xc, yc), as SimTwo rounds it."""
        for i in range(round(r) + 1):
            dx = math.sqrt(max(r * r - i * i, 0.0))
            for j in range(-round(dx) + 1, round(dx)):
                self.astar.block("AddAStarObstacleCircle", round(xc + j), round(yc + i))
                self.astar.block("AddAStarObstacleCircle", round(xc + j), round(yc - i))

    def AddAStarObstacleRect(self, xi: float, yi: float, xf: float, yf: float) -> None:
        """Block the cells from (xi, yi) to (xf, yf), both included."""
        for y in range(round(yi), round(yf) + 1):
            for x in range(round(xi), round(xf) + 1):
                self.astar.block("AddAStarObstacleRect", x, y)

    def CalcAStarPath(self) -> None:
        """Search from the start to the target; the path is then GetAStarPath*'s."""
        self.astar.solve()

    def GetAStarPathPoint(self, i: int) -> TPoint:
        """Cell i of the path from the start (0) to the target; past its end, the target."""
        path = self.astar.path
        if not path or i < 0:
            raise ScriptError(f"GetAStarPathPoint: no point {i} (GetAStarPathCount is "
                              f"{len(path)})")  # fmt: skip
        x, y = path[min(i, len(path) - 1)]
        return TPoint(x, y)

    def GetAStarPathCount(self) -> int:
        """Cells on the path, start and target included; 0 when the target is unreachable."""
        return len(self.astar.path)
