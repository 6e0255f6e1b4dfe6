"""The CNN pose estimator: datasets, training, evaluation and inference."""

__all__: list[str] = []
