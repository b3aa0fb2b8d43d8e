"""The geometry of Lego-like bricks, one definition for the renderer, perception and the arm.

Lego's dimensions: an 8 mm stud pitch, bodies 0.2 mm shorter than n x 8 mm (the play between
neighbours), a 9.6 mm brick height, studs 4.8 mm across and 1.7 mm high. A brick's size is named
``'AxB'`` in studs (``'2x4'``), either way round.
"""

from __future__ import annotations

__all__ = ["PITCH_M", "PLAY_M", "BRICK_H_M", "STUD_D_M", "STUD_H_M", "studs", "body_m"]

PITCH_M = 0.008
PLAY_M = 0.0002
BRICK_H_M = 0.0096
STUD_D_M = 0.0048
STUD_H_M = 0.0017


def studs(size: str) -> tuple[int, int]:
    """(long, short) studs of a brick named ``'AxB'``.

    >>> studs("4x2")
    (4, 2)
    """
    a, b = (int(v) for v in size.split("x"))
    return max(a, b), min(a, b)


def body_m(size: str) -> tuple[float, float, float]:
    """(long, short, height) of the body of a brick named ``'AxB'``, metres (studs left out).

    >>> tuple(round(1000 * v, 1) for v in body_m("2x4"))
    (31.8, 15.8, 9.6)
    """
    nx, ny = studs(size)
    return nx * PITCH_M - PLAY_M, ny * PITCH_M - PLAY_M, BRICK_H_M
