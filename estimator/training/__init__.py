"""Training the pose CNN: configuration, splits, epochs, curves, warm starts, checkpoints
that resume an interrupted training, any device (`estimator.device`) and torchrun's
distributed data parallel (`distributed`). May import scenes, estimator.data,
estimator.model, estimator.markers and the estimator's root modules."""
