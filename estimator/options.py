"""Names of the estimator's choices, importable without PyTorch (for the command line)."""

PRESETS = ("default", "paper")
HEADS = ("paper", "spatial", "pooled")
TARGETS = ("position", "orientation")
LOSSES = ("mse", "huber")
