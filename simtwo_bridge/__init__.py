"""The ``simtwo-bridge`` command line, assembled from every package's commands.

No package imports this one: it sits above them all (scenes ← estimator ← bridge ← sim ← pascal).
"""
