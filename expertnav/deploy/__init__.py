"""From a checkpoint to a robot: ONNX export -> runtime (numpy and onnxruntime only) -> ROS nodes."""
