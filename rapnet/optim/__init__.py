"""Optimisation and refinement on any :class:`~rapnet.types.CostVolume`.

* volume -> volume: :func:`sgm` (semi-global aggregation, 4 or 8 paths)
* volume -> disparity: :func:`wta`, :func:`graphcut` (alpha-expansion, small crops)
* refinement: :func:`subpixel`, :func:`lr_check`, :func:`uniqueness`,
  :func:`median_filter`, :func:`fill_holes`, :func:`border_fill`
"""

from rapnet.optim.graphcut import energy, graphcut
from rapnet.optim.refine import SUBPIXEL_METHODS, border_fill, fill_holes, lr_check, lr_consistency, median_filter, subpixel, uniqueness
from rapnet.optim.sgm import PATHS_4, PATHS_8, sgm
from rapnet.optim.wta import index_to_disparity, right_wta_index, winners, wta, wta_index

__all__ = [
    "sgm", "PATHS_4", "PATHS_8", "wta", "wta_index", "right_wta_index", "winners", "index_to_disparity",
    "graphcut", "energy", "subpixel", "lr_check", "lr_consistency", "uniqueness", "median_filter", "fill_holes",
    "border_fill", "SUBPIXEL_METHODS",
]
