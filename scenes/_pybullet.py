"""PyBullet, imported without its start-up banner."""

from scenes._quiet import quiet_stdout

with quiet_stdout():  # pybullet prints its build time on import, which would spoil --json
    import pybullet as pb

__all__ = ["pb"]
