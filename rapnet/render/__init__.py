"""Self-rendered stereo data: MuJoCo scenes (bin, flying, rooms) for the user's rig.

Modules: ``gl`` (headless OpenGL backend), ``rig`` (rig model from a calibration file),
``config`` (scene-family configs), ``textures`` and ``sensor`` (domain randomisation),
``scene``, ``bin``, ``families`` (scene generation), ``renderer`` (colour, depth, ids),
``groundtruth`` (disparity, occlusion, warp check), ``sample`` and ``writer`` (dataset),
``dataset`` (a torch Dataset over rendered folders; imports torch).

mujoco is imported lazily (after :func:`rapnet.render.gl.select_backend`), so importing
this package is cheap and sets no OpenGL state.
"""

from rapnet.render.config import BinConfig, FlyingConfig, RoomsConfig, load_scene_config
from rapnet.render.rig import RenderRig, default_rig_path, load_rig

__all__ = ["RenderRig", "load_rig", "default_rig_path", "BinConfig", "FlyingConfig", "RoomsConfig",
           "load_scene_config", "render_dataset", "bundled_scene_path"]


def render_dataset(*args, **kwargs):
    """See :func:`rapnet.render.writer.render_dataset`."""
    from rapnet.render.writer import render_dataset as _rd

    return _rd(*args, **kwargs)


def bundled_scene_path():
    """Folder of the bundled bin scene (one 640x480 pair of the default rig, rig.yaml)."""
    from pathlib import Path

    return Path(__file__).resolve().parent.parent / "data" / "bin_scene"
