"""rapnet: stereo perception for a desktop bin-picking robot.

Calibration and rectification, classical and learned (Luo et al. 2016) stereo matching,
self-rendered training data, ONNX deployment, and the arm back end.
"""

__version__ = "0.1.0"
