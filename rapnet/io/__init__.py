"""File formats and datasets: PFM, disparity PNG, colour maps, PLY, calibration, datasets."""

from rapnet.io.atomic import atomic_folder, atomic_path, atomic_write_bytes, atomic_write_text
from rapnet.io.calibration import load_calibration, save_calibration
from rapnet.io.datasets import StereoSample, dataset_name, iter_scenes, open_dataset, read_scene, write_scene
from rapnet.io.images import (
    colorize_disparity,
    read_disparity,
    read_disparity_png,
    read_image,
    to_gray_float,
    write_disparity,
    write_disparity_color,
    write_disparity_png,
    write_image,
)
from rapnet.io.pfm import encode_pfm, read_pfm, write_pfm
from rapnet.io.ply import read_ply, write_ply

__all__ = [
    "atomic_folder", "atomic_path", "atomic_write_bytes", "atomic_write_text",
    "load_calibration", "save_calibration",
    "StereoSample", "dataset_name", "iter_scenes", "open_dataset", "read_scene", "write_scene",
    "colorize_disparity", "read_disparity", "read_disparity_png", "read_image", "to_gray_float",
    "write_disparity", "write_disparity_color", "write_disparity_png", "write_image",
    "encode_pfm", "read_pfm", "write_pfm", "read_ply", "write_ply",
]
