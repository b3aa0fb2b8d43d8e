"""``rapnet stream``: rectified frame pairs from cameras, a side-by-side camera, videos or folders.

::

    rapnet stream --cameras 0 1 --rig rig.yaml --frames 200
    rapnet stream --folders L R --rig rig.yaml --save rectified/
"""

from __future__ import annotations

__all__ = ["register"]


def register(subparsers) -> None:
    from rapnet.streams import add_stream_arguments, run_stream

    p = subparsers.add_parser(
        "stream", help="read synchronised pairs, rectify on the fly, print per-stage timings"
    )
    add_stream_arguments(p)
    p.set_defaults(func=run_stream)
