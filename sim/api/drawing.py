"""What SimTwo draws for a script: trails (``AddTrailNode``…) and charts (``ChartSeries*``).

Headless there is no window: trails and chart series are kept (world metres for trails,
the script's x, y for charts) so that a run can draw them to files (``paths.png``,
``charts.png``). Colours are kept as the script set them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from sim.api.base import APIBase, ScriptError

MAX_TRAILS = 64  # SimTwo's trails are a fixed set; scripts use a handful


@dataclass
class Trail:
    """One trail: its nodes (x, y, z m, world) and colour (r, g, b 0–255)."""

    nodes: list[tuple[float, float, float]] = field(default_factory=list)
    color: tuple[int, int, int] = (255, 0, 0)


@dataclass
class Chart:
    """One chart: its series of (x, y) points, colours (TColor) and axis limits."""

    series: list[list[tuple[float, float]]] = field(default_factory=lambda: [[]])
    colors: dict[int, int] = field(default_factory=dict)
    limits: tuple[float, float, float, float] | None = None  # xmin, xmax, ymin, ymax


class DrawingAPI(APIBase):
    """Trails and charts, recorded."""

    def _setup_drawing(self) -> None:
        self.trails: dict[int, Trail] = {}
        self.charts: dict[int, Chart] = {}

    def _trail(self, fn: str, T: int) -> Trail:
        self._index(fn, "trail", T, MAX_TRAILS)
        return self.trails.setdefault(T, Trail())

    def AddTrailNode(self, T: int, x: float, y: float, z: float) -> None:
        """Add a point (m, world) at the end of trail T."""
        self._trail("AddTrailNode", T).nodes.append((x, y, z))

    def DelTrailNode(self, T: int) -> None:
        """Remove trail T's oldest point."""
        nodes = self._trail("DelTrailNode", T).nodes
        if nodes:
            nodes.pop(0)

    def ClearTrail(self, T: int) -> None:
        """Remove every point of trail T."""
        self._trail("ClearTrail", T).nodes.clear()

    def SetTrailColor(self, T: int, Red: int, Green: int, Blue: int) -> None:
        """Trail T's colour, 0–255 each."""
        self._trail("SetTrailColor", T).color = (Red & 255, Green & 255, Blue & 255)

    def _chart(self, ChartIndex: int) -> Chart:
        return self.charts.setdefault(ChartIndex, Chart())

    def _series(self, fn: str, ChartIndex: int, SeriesIndex: int) -> list[tuple[float, float]]:
        chart = self._chart(ChartIndex)
        if SeriesIndex < 0:
            raise ScriptError(f"{fn}: no series {SeriesIndex}")
        while len(chart.series) <= SeriesIndex:
            chart.series.append([])
        return chart.series[SeriesIndex]

    def ChartSeriesAddXY(self, ChartIndex: int, SeriesIndex: int, X: float, Y: float) -> None:
        """Add the point (X, Y) to a series of a chart."""
        self._series("ChartSeriesAddXY", ChartIndex, SeriesIndex).append((X, Y))

    def ChartSeriesClear(self, ChartIndex: int, SeriesIndex: int) -> None:
        """Remove every point of a series."""
        self._series("ChartSeriesClear", ChartIndex, SeriesIndex).clear()

    def ChartSetAxisMinMax(self, ChartIndex: int, Xmin: float, Xmax: float, Ymin: float,
                           Ymax: float) -> None:  # fmt: skip
        """A chart's axis limits."""
        self._chart(ChartIndex).limits = (Xmin, Xmax, Ymin, Ymax)

    def ChartSeriesSetColor(self, ChartIndex: int, SeriesIndex: int, newColor: int) -> None:
        """A series' colour (TColor, $BBGGRR)."""
        self._series("ChartSeriesSetColor", ChartIndex, SeriesIndex)
        self._chart(ChartIndex).colors[SeriesIndex] = newColor

    def ChartSeriesGetCount(self, ChartIndex: int) -> int:
        """How many series a chart has."""
        return len(self._chart(ChartIndex).series)

    def ChartSeriesSetCount(self, ChartIndex: int, SeriesCount: int) -> None:
        """Give a chart exactly `SeriesCount` series (new ones empty)."""
        chart = self._chart(ChartIndex)
        n = max(0, SeriesCount)
        chart.series = chart.series[:n] + [[] for _ in range(n - len(chart.series))]

    def ChartSeriesCreate(self, ChartIndex: int) -> int:
        """Add an empty series to a chart; its index."""
        chart = self._chart(ChartIndex)
        chart.series.append([])
        return len(chart.series) - 1

    def ChartSeriesDeleteAll(self, ChartIndex: int) -> None:
        """Remove every series of a chart."""
        self._chart(ChartIndex).series = []
