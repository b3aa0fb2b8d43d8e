"""Fuzzing the file parsers: any bytes give a result or a RapnetError naming the file.

Parsers: PFM, 16-bit disparity PNG, OpenCV calibration YAML, ROS camera_info, stereo
presets and training configs. Inputs: random bytes, mutations of a valid file
(truncated, bytes flipped, tokens inserted, header dimensions forged) and, for the YAML
ones, valid YAML with wrong types, NaN/inf and missing keys.

``RAPNET_FUZZ_EXAMPLES`` raises the examples per test for a longer campaign, e.g.
``RAPNET_FUZZ_EXAMPLES=20000 pytest tests/io/test_fuzz_parsers.py --hypothesis-show-statistics``.
"""

from __future__ import annotations

import atexit
import os
import shutil
import struct
import tempfile
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rapnet.errors import RapnetError
from rapnet.io import encode_pfm, read_disparity, read_pfm, save_calibration
from rapnet.io.calibration import load_calibration
from rapnet.io.camera_info import load_camera_info, load_stereo_camera_info, save_stereo_camera_info
from rapnet.stereo import PRESET_DIR, load_config as load_stereo_config
from rapnet.train.config import load_config as load_train_config
from rapnet.types import StereoCalibration

EXAMPLES = int(os.environ.get("RAPNET_FUZZ_EXAMPLES", "150"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
_DIR = Path(tempfile.mkdtemp(prefix="rapnet-fuzz-"))  # one folder for all examples (no per-example fixture)
atexit.register(shutil.rmtree, _DIR, ignore_errors=True)
TRAIN_CONFIG = Path(__file__).resolve().parents[2] / "rapnet" / "configs" / "train" / "luo9n-cpu.yaml"


def _valid_files() -> dict[str, bytes]:
    calib = StereoCalibration.ideal(64, 48, 60.0, 0.05)
    save_calibration(_DIR / "rig.yaml", calib)
    save_stereo_camera_info(_DIR / "left.yaml", _DIR / "right.yaml", calib)
    d = (np.random.default_rng(0).random((6, 9)) * 60).astype(np.float32)
    ok, png = cv2.imencode(".png", np.round(d * 256).astype(np.uint16))
    assert ok
    return {
        "pfm": encode_pfm(d), "pfm3": encode_pfm(np.dstack([d, d, d]), little_endian=False),
        "png": png.tobytes(), "calib": (_DIR / "rig.yaml").read_bytes(),
        "left": (_DIR / "left.yaml").read_bytes(), "right": (_DIR / "right.yaml").read_bytes(),
        "preset": (PRESET_DIR / "census-sgm.yaml").read_bytes(), "train": TRAIN_CONFIG.read_bytes(),
    }


VALID = _valid_files()
TOKENS = [b"{", b"}", b"[", b"]", b":", b"- ", b"\n", b"\n  ", b"'", b'"', b"\x00", b"\xff\xfe", b"&a ", b"*a",
          b"!!opencv-matrix", b"!!python/object:os.system", b".nan", b"-.inf", b"99999999999999999999",
          b"1e999", b"%YAML:1.0\n", b"---\n", b"Pf\n", b"PF\n", b"-1.0\n", b"0\n", b"4294967295 ", b"IHDR"]


@st.composite
def mutated(draw, base: bytes) -> bytes:
    """``base`` truncated, with bytes overwritten, tokens inserted or a span deleted."""
    b = bytearray(base)
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["truncate", "flip", "insert", "delete", "duplicate"]))
        i = draw(st.integers(0, max(len(b) - 1, 0)))
        if op == "truncate":
            b = b[:i]
        elif op == "flip" and b:
            b[i] = draw(st.integers(0, 255))
        elif op == "insert":
            b[i:i] = draw(st.sampled_from(TOKENS))
        elif op == "delete":
            del b[i:i + draw(st.integers(1, 16))]
        elif op == "duplicate":
            b[i:i] = b[i:i + draw(st.integers(1, 64))]
    return bytes(b)


def _inputs(base: bytes, *extra) -> st.SearchStrategy[bytes]:
    return st.one_of(st.binary(max_size=300), mutated(base), *extra)


def _pfm_headers() -> st.SearchStrategy[bytes]:
    """PFM headers with forged dimensions and scales over a short body."""
    return st.builds(lambda k, w, h, s, body: k + f"\n{w} {h}\n{s}\n".encode() + body,
                     st.sampled_from([b"Pf", b"PF"]), st.integers(0, 2**40), st.integers(0, 2**40),
                     st.sampled_from(["-1.0", "1.0", "0", "-0.0", "1e999", "-1e999", "e", "+"]),
                     st.binary(max_size=64))


def _png_headers() -> st.SearchStrategy[bytes]:
    """The valid PNG with its IHDR rewritten (dimensions, depth, colour type), CRC fixed."""
    def forge(w, h, depth, colour):
        b = bytearray(VALID["png"])
        b[16:29] = struct.pack(">IIBBBBB", w, h, depth, colour, 0, 0, 0)
        b[29:33] = struct.pack(">I", zlib.crc32(bytes(b[12:29])))
        return bytes(b)
    return st.builds(forge, st.integers(0, 2**32 - 1), st.integers(0, 2**32 - 1),
                     st.sampled_from([0, 1, 8, 16, 33]), st.sampled_from([0, 2, 3, 4, 6, 7]))


# valid YAML with the right keys but values of any type (NaN/inf included) and keys left out
_SCALARS = st.one_of(st.none(), st.booleans(), st.integers(-2**70, 2**70), st.floats(allow_nan=True),
                     st.text(max_size=8))
_VALUES = st.recursive(_SCALARS, lambda c: st.lists(c, max_size=5) | st.dictionaries(st.text(max_size=6), c,
                                                                                       max_size=4), max_leaves=12)


def _yaml_of(base: bytes) -> st.SearchStrategy[bytes]:
    """The valid file parsed, some keys dropped, some values replaced by anything."""
    text = base.decode()
    text = "\n".join(line for line in text.splitlines() if not line.startswith("%"))
    tree = yaml.safe_load(text.replace("!!opencv-matrix", ""))

    def edit(drop, changes):
        d = dict(tree)
        for k in drop:
            d.pop(k, None)
        for k, v in changes.items():
            if isinstance(d.get(k), dict) and isinstance(v, tuple):
                d[k] = {**d[k], v[0]: v[1]}
            else:
                d[k] = v[1] if isinstance(v, tuple) else v
        return yaml.safe_dump(d).encode()

    keys = st.sampled_from(sorted(tree))
    inner = st.tuples(st.sampled_from(["rows", "cols", "data", "name", "p1", "lr", "window", "preset", "size"]),
                      _VALUES)
    return st.builds(edit, st.lists(keys, max_size=3), st.dictionaries(keys, _VALUES | inner, max_size=3))


def _check(parse, data: bytes, name: str) -> None:
    path = _DIR / name
    path.write_bytes(data)
    try:
        parse(path)
    except RapnetError as exc:
        assert path.name in str(exc), f"the error does not name the file: {exc}"


@FUZZ
@given(_inputs(VALID["pfm"], mutated(VALID["pfm3"]), _pfm_headers()))
def test_pfm_reader_never_crashes(data):
    _check(read_pfm, data, "fuzz.pfm")


@FUZZ
@given(_inputs(VALID["png"], _png_headers()))
def test_disparity_png_reader_never_crashes(data):
    _check(read_disparity, data, "fuzz.png")


@FUZZ
@given(_inputs(VALID["calib"], _yaml_of(VALID["calib"])))
def test_calibration_reader_never_crashes(data):
    _check(load_calibration, data, "fuzz-rig.yaml")


@FUZZ
@given(_inputs(VALID["left"], _yaml_of(VALID["left"]), _yaml_of(VALID["right"])))
def test_camera_info_reader_never_crashes(data):
    _check(load_camera_info, data, "fuzz-cam.yaml")
    right = _DIR / "right.yaml"
    right.write_bytes(VALID["right"])
    _check(lambda p: load_stereo_camera_info(p, right), data, "fuzz-cam.yaml")


@FUZZ
@given(_inputs(VALID["preset"], _yaml_of(VALID["preset"])))
def test_stereo_preset_reader_never_crashes(data):
    _check(load_stereo_config, data, "fuzz-preset.yaml")


@FUZZ
@given(_inputs(VALID["train"], _yaml_of(VALID["train"])))
def test_train_config_reader_never_crashes(data):
    _check(load_train_config, data, "fuzz-train.yaml")


def test_the_valid_files_parse():
    # the seeds of the mutations are themselves accepted: the fuzz tests reach deep states
    for name, parse in [("pfm", read_pfm), ("png", read_disparity), ("calib", load_calibration),
                        ("left", load_camera_info), ("preset", load_stereo_config), ("train", load_train_config)]:
        path = _DIR / f"valid-{name}.{'yaml' if name not in ('pfm', 'png') else name}"
        path.write_bytes(VALID[name])
        parse(path)


@pytest.mark.parametrize("text, message", [
    (b"%YAML:1.0\nimage_width: 64\nimage_height: 48\nK1: !!opencv-matrix\n   rows: 3\n   cols[: 3\n", "K1"),
    (b"\x89\xff\xfe not text", "not a text file"),
    (VALID["calib"].replace(b"image_height: 48", b"image_height: .nan"), "image_height"),
    (VALID["calib"].replace(b"rows: 3", b"rows: 3000000000", 1), "rows must be an integer"),
])
def test_calibration_errors_found_by_fuzzing(text, message):
    # the first made OpenCV's own parser abort the process (double free); now a typed error
    _check_raises(load_calibration, text, "bad-rig.yaml", message)


def _check_raises(parse, data: bytes, name: str, message: str) -> None:
    path = _DIR / name
    path.write_bytes(data)
    with pytest.raises(RapnetError, match=message) as info:
        parse(path)
    assert name in str(info.value)
