"""Synchronised stereo frame pairs from cameras, videos or image folders, rectified on the fly.

Sources (each yields ``(left, right)`` numpy frames as OpenCV holds them):

* :class:`CapturePairSource`: two ``cv2.VideoCapture`` (camera indices or video files).
  Both devices are ``grab()``-ed first and ``retrieve()``-d after, so the two exposures
  are as close in time as the drivers allow; the gap between the grabs is timed.
* :class:`SideBySidePairSource`: one capture whose frames hold left | right side by side
  (many USB stereo cameras).
* :class:`FolderPairSource`: two folders (or globs) of images, paired in sorted order.

:class:`StereoStream` wraps a source, rectifies each pair with a
:class:`~rapnet.calib.rectify.CvRectifier` or
:class:`~rapnet.calib.rectify.KorniaRectifier` (photometric correction included when
the rectifier has one), yields :class:`~rapnet.types.StereoPair` objects carrying the
rectified calibration, and keeps per-stage timings (:class:`StageTimes`).
"""

from __future__ import annotations

import glob
import os
import time
from collections import defaultdict
from pathlib import Path
from typing import Iterator, Optional, Union

import cv2
import numpy as np

from rapnet.errors import FormatError, NotConnectedError, ShapeError
from rapnet.types import StereoPair

__all__ = ["PairSource", "CapturePairSource", "SideBySidePairSource", "FolderPairSource", "StageTimes",
           "StereoStream", "add_stream_arguments", "run_stream", "main"]

Device = Union[int, str, os.PathLike]
_IMAGE_EXT = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm"}


class StageTimes:
    """Wall-clock time per named stage, in seconds; summaries in milliseconds."""

    def __init__(self) -> None:
        self._t: dict[str, list[float]] = defaultdict(list)

    def add(self, stage: str, seconds: float) -> None:
        self._t[stage].append(float(seconds))

    def last_ms(self) -> dict[str, float]:
        return {k: v[-1] * 1000 for k, v in self._t.items() if v}

    def mean_ms(self) -> dict[str, float]:
        return {k: float(np.mean(v)) * 1000 for k, v in self._t.items() if v}

    def count(self, stage: str) -> int:
        return len(self._t.get(stage, []))

    def format(self) -> str:
        """One line: ``stage mean ms`` per stage and the frame rate the total allows."""
        m = self.mean_ms()
        parts = [f"{k} {v:.1f} ms" for k, v in m.items()]
        if m.get("total"):
            parts.append(f"({1000.0 / m['total']:.1f} pairs/s)")
        return ", ".join(parts)


class PairSource:
    """Base of the frame-pair sources: iterate for ``(left, right)``, close when done."""

    times: StageTimes

    def read(self) -> Optional[tuple[np.ndarray, np.ndarray]]:
        """The next pair, or None at the end of a finite source."""
        raise NotImplementedError

    def close(self) -> None:
        """Release the devices/files (idempotent)."""

    def __iter__(self) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        while True:
            pair = self.read()
            if pair is None:
                return
            yield pair

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _is_file(device: Device) -> bool:
    return not isinstance(device, int)


def _open_capture(device: Device, width: Optional[int], height: Optional[int], fps: Optional[float]) -> cv2.VideoCapture:
    if _is_file(device) and not Path(device).is_file():
        raise NotConnectedError(f"video file not found: {device}")
    cap = cv2.VideoCapture(device if isinstance(device, int) else str(device))
    if not cap.isOpened():
        what = f"camera {device}" if isinstance(device, int) else f"video {device}"
        raise NotConnectedError(f"cannot open {what}; check the index/path and that no other program holds it")
    if width:
        cap.set(cv2.CAP_PROP_FRAME_WIDTH, width)
    if height:
        cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
    if fps:
        cap.set(cv2.CAP_PROP_FPS, fps)
    return cap


class CapturePairSource(PairSource):
    """Two synchronised captures: camera indices (``0``, ``1``) or video files.

    Args:
        left, right: device index or video path of each camera.
        width, height, fps: requested camera mode (ignored by video files).
    """

    def __init__(self, left: Device, right: Device, width: Optional[int] = None, height: Optional[int] = None,
                 fps: Optional[float] = None) -> None:
        self.times = StageTimes()
        self.live = not (_is_file(left) and _is_file(right))
        self._caps = [_open_capture(left, width, height, fps)]
        try:
            self._caps.append(_open_capture(right, width, height, fps))
        except NotConnectedError:
            self.close()
            raise
        self._names = (str(left), str(right))

    def read(self) -> Optional[tuple[np.ndarray, np.ndarray]]:
        if not self._caps:
            raise NotConnectedError("source is closed")
        t0 = time.perf_counter()
        ok_l = self._caps[0].grab()
        ok_r = self._caps[1].grab()
        t1 = time.perf_counter()
        if not (ok_l and ok_r):
            if not self.live:
                return None  # end of the videos
            lost = self._names[0] if not ok_l else self._names[1]
            raise NotConnectedError(f"camera {lost} delivered no frame; was it unplugged?")
        ok_l, left = self._caps[0].retrieve()
        ok_r, right = self._caps[1].retrieve()
        if not (ok_l and ok_r):
            if not self.live:
                return None
            raise NotConnectedError("a camera grabbed a frame but could not decode it")
        self.times.add("grab skew", t1 - t0)
        self.times.add("read", time.perf_counter() - t0)
        return left, right

    def close(self) -> None:
        for c in self._caps:
            c.release()
        self._caps = []


class SideBySidePairSource(PairSource):
    """One capture whose frames are ``left | right`` side by side (each half one camera)."""

    def __init__(self, device: Device, width: Optional[int] = None, height: Optional[int] = None,
                 fps: Optional[float] = None) -> None:
        self.times = StageTimes()
        self.live = not _is_file(device)
        self._cap: Optional[cv2.VideoCapture] = _open_capture(device, width, height, fps)

    def read(self) -> Optional[tuple[np.ndarray, np.ndarray]]:
        if self._cap is None:
            raise NotConnectedError("source is closed")
        t0 = time.perf_counter()
        ok, frame = self._cap.read()
        if not ok:
            if self.live:
                raise NotConnectedError("side-by-side camera delivered no frame; was it unplugged?")
            return None
        w = frame.shape[1]
        if w % 2:
            raise ShapeError(f"side-by-side frames need an even width, got {w}")
        left, right = frame[:, : w // 2].copy(), frame[:, w // 2 :].copy()
        self.times.add("read", time.perf_counter() - t0)
        return left, right

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None


def _list_images(spec: Union[str, os.PathLike]) -> list[str]:
    p = Path(spec)
    if p.is_dir():
        files = sorted(str(f) for f in p.iterdir() if f.suffix.lower() in _IMAGE_EXT)
    else:
        files = sorted(glob.glob(os.path.expanduser(str(spec))))
    if not files:
        raise FormatError(f"no images found in {spec}")
    return files


class FolderPairSource(PairSource):
    """Pairs of images from two folders (or glob patterns), matched in sorted order.

    Args:
        left, right: folder or glob of each camera's images.
        gray: read as grey (H, W) instead of BGR (H, W, 3).
    """

    def __init__(self, left: Union[str, os.PathLike], right: Union[str, os.PathLike], gray: bool = False) -> None:
        self.times = StageTimes()
        self.left_files = _list_images(left)
        self.right_files = _list_images(right)
        if len(self.left_files) != len(self.right_files):
            raise ShapeError(f"{len(self.left_files)} left images in {left} but {len(self.right_files)} right "
                             f"images in {right}; each left image needs its right partner")
        self._flag = cv2.IMREAD_GRAYSCALE if gray else cv2.IMREAD_COLOR
        self._i = 0

    def __len__(self) -> int:
        return len(self.left_files)

    def read(self) -> Optional[tuple[np.ndarray, np.ndarray]]:
        if self._i >= len(self.left_files):
            return None
        t0 = time.perf_counter()
        pair = []
        for f in (self.left_files[self._i], self.right_files[self._i]):
            img = cv2.imread(f, self._flag)
            if img is None:
                raise FormatError(f"cannot decode image {f}")
            pair.append(img)
        self._i += 1
        self.times.add("read", time.perf_counter() - t0)
        return pair[0], pair[1]


class StereoStream:
    """Rectified :class:`StereoPair` objects from a source, with per-stage timings.

    Args:
        source: any :class:`PairSource`.
        rectifier: a ``CvRectifier`` (numpy) or ``KorniaRectifier`` (via its
            ``rectify_pair``); None passes frames through.
        assume_rectified: mark unrectified pass-through pairs as rectified (frames that
            were rectified upstream).

    Stages timed (``stream.times``): ``read``, ``rectify``, ``total``.
    """

    def __init__(self, source: PairSource, rectifier=None, assume_rectified: bool = False) -> None:
        self.source = source
        self.rectifier = rectifier
        self.assume_rectified = assume_rectified
        self.times = StageTimes()

    def _rectify(self, left: np.ndarray, right: np.ndarray) -> StereoPair:
        if self.rectifier is None:
            return StereoPair(left, right, rectified=self.assume_rectified)
        if hasattr(self.rectifier, "rectify_pair"):
            return self.rectifier.rectify_pair(left, right)
        return self.rectifier(left, right)

    def __iter__(self) -> Iterator[StereoPair]:
        while True:
            t0 = time.perf_counter()
            pair = self.source.read()
            if pair is None:
                return
            t1 = time.perf_counter()
            out = self._rectify(*pair)
            t2 = time.perf_counter()
            self.times.add("read", t1 - t0)
            self.times.add("rectify", t2 - t1)
            self.times.add("total", t2 - t0)
            yield out

    def take(self, n: int) -> list[StereoPair]:
        """The next ``n`` pairs (fewer at the end of a finite source)."""
        out = []
        for pair in self:
            out.append(pair)
            if len(out) == n:
                break
        return out

    def close(self) -> None:
        self.source.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()



def _device(text: str) -> Device:
    return int(text) if text.isdigit() else text


def add_stream_arguments(ap) -> None:
    """Add the stream options (source, rig, photometric, frames, save) to an argparse parser."""
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--cameras", nargs=2, metavar=("LEFT", "RIGHT"), help="two camera indices (or videos)")
    src.add_argument("--side-by-side", metavar="DEV", help="one camera index or video holding left|right")
    src.add_argument("--videos", nargs=2, metavar=("LEFT", "RIGHT"), help="two video files")
    src.add_argument("--folders", nargs=2, metavar=("LEFT", "RIGHT"), help="two image folders or globs")
    ap.add_argument("--rig", help="rig file (OpenCV YAML) to rectify with; without it frames pass through")
    ap.add_argument("--kornia", action="store_true", help="rectify with kornia on tensors instead of cv2")
    ap.add_argument("--photometric", help="photometric correction JSON from `rapnet calibrate --photometric`")
    ap.add_argument("--frames", type=int, default=100, help="stop after this many pairs")
    ap.add_argument("--save", help="write rectified pairs here as NNNNNN_left.png / _right.png")


def main(argv: Optional[list[str]] = None) -> int:
    """``python -m rapnet.streams``: read pairs, rectify them, print per-stage timings.

    Examples::

        python -m rapnet.streams --cameras 0 1 --rig rig.yaml --frames 100
        python -m rapnet.streams --side-by-side 0 --rig rig.yaml --kornia
        python -m rapnet.streams --folders L R --rig rig.yaml --photometric p.json --save out/
    """
    import argparse

    ap = argparse.ArgumentParser(prog="python -m rapnet.streams", description="rectified stereo frame pairs")
    add_stream_arguments(ap)
    return run_stream(ap.parse_args(argv))


def run_stream(args) -> int:
    """Run a stream from parsed :func:`add_stream_arguments` options; print the timings."""
    import sys

    from rapnet.errors import RapnetError

    try:
        if args.cameras:
            source: PairSource = CapturePairSource(_device(args.cameras[0]), _device(args.cameras[1]))
        elif args.side_by_side:
            source = SideBySidePairSource(_device(args.side_by_side))
        elif args.videos:
            source = CapturePairSource(args.videos[0], args.videos[1])
        else:
            source = FolderPairSource(args.folders[0], args.folders[1])
        rectifier = None
        if args.rig:
            from rapnet.calib.photometric import load_photometric
            from rapnet.calib.rectify import CvRectifier, KorniaRectifier, RectificationMaps

            maps = RectificationMaps.from_file(args.rig)  # each frame's size is checked against it
            phot = load_photometric(args.photometric) if args.photometric else None
            rectifier = KorniaRectifier(maps, photometric=phot) if args.kornia else CvRectifier(maps, phot)
        with StereoStream(source, rectifier) as stream:
            for i, pair in enumerate(stream.take(args.frames)):
                if args.save:
                    from rapnet.io.images import write_image

                    for side, img in (("left", pair.left), ("right", pair.right)):
                        write_image(Path(args.save) / f"{i:06d}_{side}.png", np.clip(img, 0, 255).astype(np.uint8))
        n = stream.times.count("total")
        print(f"{n} pairs: {stream.times.format()}")
        if source.times.mean_ms().get("grab skew") is not None:
            print(f"grab skew between the cameras: {source.times.mean_ms()['grab skew']:.2f} ms mean")
    except RapnetError as exc:
        print(f"rapnet.streams: error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
