"""The marker methods: ArUco detection and PnP, the learnt marker map, the random forest, the
baselines built from them, and their fusion with the CNN. May import scenes, estimator.data,
estimator.model and the estimator's root modules."""
