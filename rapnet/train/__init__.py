"""Training of the Luo network on rendered pairs: config, data, loss, loop, checkpoints."""

from rapnet.train.config import TrainConfig, config_from_dict, config_to_dict, load_config

__all__ = ["TrainConfig", "config_from_dict", "config_to_dict", "load_config"]
