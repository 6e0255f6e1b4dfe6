"""Evaluation and reports: scoring models on datasets, the paper's tables and plots, a
training's results as a model directory, and the comparison of every method. May import every
other part of the estimator."""
