"""The network: backbones, heads, the pose model, backbone features, model directories,
ONNX export and inference. May import scenes, estimator.data and the estimator's root modules."""
