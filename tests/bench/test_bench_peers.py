import numpy as np
import pytest

from rapnet.bench import peers
from rapnet.errors import ConfigError, ShapeError
from rapnet.metrics import bad_pixel_rate
from rapnet.types import Disparity


def _shifted_pair(rng, d=6, h=48, w=96):
    """Random texture, right view shifted by a constant disparity d (x_right = x_left - d)."""
    import cv2

    base = cv2.GaussianBlur(rng.uniform(0, 255, (h, w + d)).astype(np.float32), (0, 0), 0.8)
    base = np.clip(base * 3 - 255, 0, 255).astype(np.uint8)
    left, right = base[:, :w], base[:, d:]  # right[x - d] = left[x]
    gt = np.full((h, w), float(d))
    return np.ascontiguousarray(left), np.ascontiguousarray(right), gt


@pytest.mark.parametrize("name", ["opencv-bm", "opencv-sgbm"])
def test_opencv_peers_find_a_constant_shift(rng, name):
    left, right, gt = _shifted_pair(rng)
    method = peers.get_method(name)
    out = method(left, right, 20)  # ndisp 20 -> 32 disparities in OpenCV, range still [0, 20)
    assert isinstance(out, Disparity) and out.shape == left.shape
    d = out.data
    assert np.isnan(d[:, :20]).all() if name == "opencv-sgbm" else np.isnan(d[:, :4]).all()
    inner = np.zeros_like(gt, bool)
    inner[8:-8, 40:-8] = True
    assert bad_pixel_rate(d, gt, 0.5, inner) < 2.0
    assert np.nanmin(d) >= 0 and np.nanmax(d) < 20


def test_opencv_peers_take_colour_and_grey(rng):
    left, right, _ = _shifted_pair(rng)
    colour = [np.dstack([left] * 3), np.dstack([right] * 3)]
    for name in ("opencv-bm", "opencv-sgbm"):
        a = peers.get_method(name)(left, right, 16).data
        b = peers.get_method(name)(*colour, 16).data
        assert a.shape == b.shape == left.shape
    np.testing.assert_array_equal(
        peers.get_method("opencv-bm")(left, right, 16).data,
        peers.get_method("opencv-bm")(*colour, 16).data,
    )


def test_elas_peer_or_clear_error(rng):
    left, right, gt = _shifted_pair(rng, h=64, w=128)
    try:
        method = peers.get_method("elas")
    except ConfigError as exc:
        assert "pip install --no-build-isolation pyelas" in str(exc) and "CPPFLAGS" in str(exc)
        return
    d = method(left, right, 16).data
    inner = np.zeros_like(gt, bool)
    inner[10:-10, 20:-10] = True
    assert bad_pixel_rate(d, gt, 1.0, inner) < 5.0
    with pytest.raises(ShapeError, match="at least 64x64"):
        method(left[:40], right[:40], 16)


def test_unknown_method_lists_known_ones():
    with pytest.raises(ConfigError, match=r"unknown method 'no-such-matcher'.*opencv-bm.*opencv-sgbm"):
        peers.get_method("no-such-matcher")


def test_register_method_and_refuse_duplicates(rng):
    def factory(value: float = 3.0):
        return lambda left, right, ndisp: Disparity(np.full(left.shape[:2], value, np.float32))

    peers.register_method("test-constant", factory, replace=True)
    try:
        out = peers.get_method("test-constant", value=2.0)(np.zeros((4, 5), np.uint8), None, 8)
        assert out.shape == (4, 5) and np.all(out.data == 2.0)
        assert "test-constant" in peers.known_methods()
        with pytest.raises(ConfigError, match="already registered"):
            peers.register_method("test-constant", factory)
        with pytest.raises(ConfigError, match="without commas"):
            peers.register_method("a,b", factory)
    finally:
        peers._REGISTRY.pop("test-constant", None)


def test_bad_sgbm_mode():
    with pytest.raises(ConfigError, match="SGBM mode"):
        peers.get_method("opencv-sgbm", mode="fast")


def test_method_modules_register_on_first_lookup(tmp_path, monkeypatch):
    (tmp_path / "h2_fake_methods.py").write_text(
        "import numpy as np\n"
        "from rapnet.bench.peers import register_method\n"
        "from rapnet.types import Disparity\n"
        "register_method('test-plugin', lambda: (lambda l, r, n: Disparity(np.zeros(l.shape[:2], np.float32))))\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(peers, "METHOD_MODULES", ["h2_fake_methods"])
    monkeypatch.setattr(peers, "_loaded", set())
    try:
        assert "test-plugin" in peers.known_methods()
        out = peers.get_method("test-plugin")(np.zeros((3, 4), np.uint8), None, 8)
        assert out.shape == (3, 4)
    finally:
        peers._REGISTRY.pop("test-plugin", None)
    monkeypatch.setattr(peers, "METHOD_MODULES", ["h2_no_such_module"])
    with pytest.raises(ConfigError, match="cannot load the methods of h2_no_such_module"):
        peers.get_method("opencv-bm")


@pytest.mark.parametrize("name, limit", [("opencv-bm", 15.0), ("opencv-sgbm", 7.5), ("elas", 6.0)])
def test_peers_on_a_real_pair(shared_stereo, name, limit):
    """Tuning guard: tsukuba bad-2 (all pixels, holes count) measured 13.3 / 6.1 / 4.7 %."""
    from rapnet.io import read_scene

    s = read_scene(shared_stereo / "middlebury2001" / "tsukuba")
    try:
        method = peers.get_method(name)
    except ConfigError:
        pytest.skip(f"{name} is not installed")
    assert bad_pixel_rate(method(s.left, s.right, s.ndisp).data, s.gt, 2.0) < limit
