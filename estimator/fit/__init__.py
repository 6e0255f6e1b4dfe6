"""``simtwo-bridge fit``: from a SimTwo scene to a pose model within a time budget.

`calibrate` times this machine; `plan` sizes the curriculum to the budget; `state` keeps the
fit's record so that a rerun continues it; `run` runs the stages; `report` writes the model
directory's report. May import every other part of the estimator but its commands.
"""
