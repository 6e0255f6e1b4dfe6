"""Datasets: pose sampling on the free floor, ambiguity, collection, shards, the dataset format,
contact sheets and image perturbations. May import scenes and the estimator's root modules."""
