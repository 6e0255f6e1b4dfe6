"""Names of the estimator's choices, importable without PyTorch (for the command line)."""

TRAINING_PRESETS = ("default", "paper")
HEADS = ("paper", "spatial", "pooled")
TARGETS = ("position", "orientation")
LOSSES = ("mse", "huber", "l1")
SCHEDULES = ("plateau", "cosine")  # the learning rate's (estimator.training.epochs.schedule)
BACKBONE_NAMES = ("efficientnet_lite0", "vgg16", "vgg16_torchvision")
RUNTIMES = ("onnx", "torch")  # what runs the network at inference (estimator.model.inference)
PARTS = ("test", "validation", "train")  # parts of a model's split that evaluate can score
