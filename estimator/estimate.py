"""What an estimator answers for one image (no heavy imports: the sim and clients use it)."""

from __future__ import annotations

from dataclasses import dataclass

from scenes import Pose2D


@dataclass(frozen=True)
class Estimate:
    """A pose estimate in SimTwo's world frame: x, y in m, theta in rad in (−π, π].

    markers: ArUco markers decoded in the image; ambiguous: none was, so the estimate is
    untrustworthy (the paper removes such images from its data; a filter should fall back on
    odometry).
    """

    x: float
    y: float
    theta: float
    markers: int
    ambiguous: bool

    @property
    def pose(self) -> Pose2D:
        return Pose2D(self.x, self.y, self.theta)
