import dataclasses

import numpy as np

from rapnet.perception.config import PerceptionConfig
from rapnet.perception.localise import Measurement
from rapnet.perception.pipeline import _heights_agree
from rapnet.perception.types import Status


def _case(top_m: float, n: int = 100):
    mask = np.zeros((20, 20), bool)
    mask[5:15, 5:15] = True
    height = np.full((20, 20), np.nan, np.float32)
    height[mask] = np.linspace(0.006, 0.012, int(mask.sum()))   # the detection disparity's heights: top ~11 mm
    return Measurement(Status.OK, height_above_floor_m=top_m), mask, height


def test_a_roi_top_far_above_the_detection_disparity_disagrees():
    cfg = PerceptionConfig()    # top band 3 mm + step 8 mm
    m, mask, height = _case(0.085)
    assert not _heights_agree(m, mask, height, cfg)
    m, mask, height = _case(0.0105)
    assert _heights_agree(m, mask, height, cfg)
    m, mask, height = _case(-0.002)   # below the detection's top by 13 mm
    assert not _heights_agree(m, mask, height, cfg)


def test_too_few_detection_heights_never_overrule():
    m, mask, height = _case(0.085)
    height[:] = np.nan
    height[5, 5:10] = 0.01
    assert _heights_agree(m, mask, height, PerceptionConfig())
    assert _heights_agree(Measurement(Status.NO_DISPARITY), mask, height, PerceptionConfig())


def _frag(tid, colour, mask, h):
    from rapnet.perception.types import Detection, Target
    from rapnet.perception.detect import blob_box

    return Target(tid, Detection(blob_box(mask), colour, mask=mask), Status.OK,
                  extra={"height_above_floor_m": h})


def test_fragment_pairs_are_touching_pieces_of_one_colour_at_one_height():
    from rapnet.perception.pipeline import fragment_pairs

    m = np.zeros((40, 60), bool)
    a, b, c, d, e = m.copy(), m.copy(), m.copy(), m.copy(), m.copy()
    a[10:20, 5:15] = True
    b[10:20, 15:25] = True      # touches a, same height
    c[10:20, 25:35] = True      # touches b, 5 mm higher: another brick on top
    d[10:20, 35:45] = True      # touches c at c's height, another colour
    e[25:30, 5:15] = True       # apart from everything
    ts = [_frag(1, "red", a, 0.0096), _frag(2, "red", b, 0.0100), _frag(3, "red", c, 0.015),
          _frag(4, "blue", d, 0.015), _frag(5, "red", e, 0.0096)]
    pairs = fragment_pairs(ts, 0.003)
    assert [(p.id, q.id) for p, q in pairs] == [(1, 2)]
    ts[3].detection.colour = "red"
    assert [(p.id, q.id) for p, q in fragment_pairs(ts, 0.003)] == [(3, 4), (1, 2)]  # nearest in height first


def _located(monkeypatch, roi_top_m: float):
    """A BrickLocator target whose ROI match puts the top ``roi_top_m`` above the floor while the
    detection disparity's heights put it ~11 mm above it (matching and measuring stubbed)."""
    from types import SimpleNamespace

    import rapnet.perception.pipeline as pl
    from rapnet.perception.detect import blob_box
    from rapnet.perception.types import Detection

    roi_disp = np.full((20, 20), 7.0, np.float32)
    det_disp = np.full((20, 20), 3.0, np.float32)

    def match(matcher, left, right, box, calib, z0, z1, unary=False):
        return SimpleNamespace(disparity=SimpleNamespace(data=roi_disp, confidence=None), timings={"total": 0.001},
                               unary=None)

    def measure(mask, disp, rig, plane, cfg, height, confidence=None, exact_floor=False, unary=None):
        roi = np.nanmax(disp) == 7.0
        return Measurement(Status.OK, centre_cam_m=np.array([0.0, 0.0, 0.4]), yaw_cam_rad=0.0,
                           long_axis_cam=np.array([1.0, 0.0, 0.0]), footprint_m=(0.0318, 0.0158),
                           sigma_m=np.full(3, 1e-3), size="2x4", height_above_floor_m=roi_top_m if roi else 0.0105)

    monkeypatch.setattr(pl, "match_roi_depth", match)
    monkeypatch.setattr(pl, "measure_brick", measure)
    _, mask, height = _case(0.0)
    loc = pl.BrickLocator(PerceptionConfig(), None, method="sad")
    floor = SimpleNamespace(plane=(np.array([0.0, 0.0, -1.0]), 0.4), height=height, known=True, exact=True)
    img = np.zeros((20, 20, 3), np.uint8)
    return loc._target(1, Detection(blob_box(mask), "red", mask=mask), img, img, None, floor, det_disp)


def test_a_target_whose_roi_and_detection_heights_disagree_is_doubtful(monkeypatch):
    t = _located(monkeypatch, 0.085)          # the ROI top 85 mm up, the detection's ~11 mm
    assert t.ok and t.extra["disparity_source"] == "detection"
    assert t.extra["height_above_floor_m"] == 0.0105 and "85.0 mm" in t.doubt


def test_a_target_whose_heights_agree_is_sure(monkeypatch):
    t = _located(monkeypatch, 0.0105)
    assert t.ok and t.extra["disparity_source"] == "roi" and t.doubt == ""


def test_a_floor_measured_from_the_table_counts_as_exact(monkeypatch):
    """Heights above a floor taken from the table around the tray (Floor.from_table) are
    measurements, as a known tray's are: the locator measures bricks on it as on a known floor."""
    import math

    import numpy as np

    import rapnet.perception.pipeline as P
    from rapnet.perception.geometry import Floor
    from rapnet.perception.types import Detection
    from rapnet.roi import Box
    from rapnet.types import StereoCalibration

    from .conftest import B, F, config_for, synthetic_scene

    img, disp, masks = synthetic_scene([((20, 20, 200), (0.0, 0.0), 0.0318, 0.0158, 0.0, 0.0096)])
    H, W = disp.shape
    calib = StereoCalibration.ideal(W, H, 2 * math.degrees(math.atan(W / 2 / F)), B)
    loc = P.BrickLocator(config_for({"bright_red": (20, 20, 200)}), calib, "sad")
    seen = []
    real = P.measure_brick

    def spy(*args, **kw):
        seen.append(kw.get("exact_floor", args[7] if len(args) > 7 else None))
        return real(*args, **kw)

    monkeypatch.setattr(P, "measure_brick", spy)
    mask = masks == 1
    ys, xs = np.nonzero(mask)
    det = Detection(Box(int(xs.min()), int(ys.min()), int(np.ptp(xs)) + 1, int(np.ptp(ys)) + 1), "bright_red", 1.0,
                    mask=mask)
    plane = (np.array([0.0, 0.0, -1.0]), 0.4)
    h = np.zeros(disp.shape, np.float32)
    for from_table in (True, False):
        loc.localise(1, det, img, img, Floor(plane, np.ones(disp.shape, bool), h, True, from_table=from_table))
    assert seen == [True, False]


def test_a_tray_the_detection_disparity_misses_is_looked_for_in_the_own_full_frame(monkeypatch):
    """A table texture the detection preset cannot match hides the tray's walls in its disparity;
    the locator then looks with its own preset's full frame, and takes that frame where it shows
    the tray. A locator whose presets are one (nothing else to look with) keeps what it has."""
    import math
    from types import SimpleNamespace

    import rapnet.perception.pipeline as P
    from rapnet.types import StereoCalibration

    from .conftest import B, F, config_for
    from .test_geometry import Z_TABLE, _tray_disparity

    walls = _tray_disparity()
    H, W = walls.shape
    flat = np.full((H, W), F * B / Z_TABLE, np.float32)
    calib = StereoCalibration.ideal(W, H, 2 * math.degrees(math.atan(W / 2 / F)), B)
    img = np.zeros((H, W, 3), np.uint8)
    cfg = config_for({"bright_red": (20, 20, 200)})
    loc = P.BrickLocator(cfg, calib, "census-sgm")              # detection by sad (the config's)
    calls = []

    def own(left, right, d0, d1):
        calls.append((d0, d1))
        return SimpleNamespace(data=walls)

    monkeypatch.setattr(loc.matcher, "compute", own)
    res = loc.locate(img, img, flat)
    assert len(calls) == 1 and res.floor.tray_found and res.detection_disparity is walls
    assert res.floor.region.sum() < 0.6 * H * W

    same = P.BrickLocator(cfg, calib, "sad")
    assert same.matcher is same.det_matcher
    res = same.locate(img, img, flat)
    assert res.floor is None or not res.floor.tray_found
    assert res.detection_disparity is flat


def test_an_empty_tray_in_the_detection_disparity_is_looked_at_again(monkeypatch):
    """A tray the detection disparity shows with nothing in it may be a false one (walls made of a
    table texture's guesses): the own full frame is taken when it shows a tray with something in
    it, and the first tray kept when the second is empty too (an empty tray is empty)."""
    import math
    from types import SimpleNamespace

    import rapnet.perception.pipeline as P
    from rapnet.types import StereoCalibration

    from .conftest import B, F, config_for
    from .test_geometry import _tray_disparity

    first, second = _tray_disparity(seed=1), _tray_disparity(seed=2)
    H, W = first.shape
    calib = StereoCalibration.ideal(W, H, 2 * math.degrees(math.atan(W / 2 / F)), B)
    img = np.zeros((H, W, 3), np.uint8)
    loc = P.BrickLocator(config_for({"bright_red": (20, 20, 200)}), calib, "census-sgm")
    monkeypatch.setattr(loc.matcher, "compute", lambda left, right, d0, d1: SimpleNamespace(data=second))
    found = {}
    monkeypatch.setattr(loc, "_detect", lambda left, right, rig, floor, disp: found.get(id(disp), []))
    monkeypatch.setattr(loc, "_target", lambda tid, det, *a: SimpleNamespace(id=tid, det=det))
    monkeypatch.setattr(loc, "_merge_fragments", lambda targets, *a: targets)
    monkeypatch.setattr(loc, "_join_hidden", lambda targets, *a: targets)
    monkeypatch.setattr(loc, "_split_unknown", lambda targets, *a: targets)
    monkeypatch.setattr(P, "recoloured", lambda targets, *a: None)

    res = loc.locate(img, img, first)
    assert res.detection_disparity is first and res.floor.tray_found and res.targets == []
    found[id(second)] = ["brick"]
    res = loc.locate(img, img, first)
    assert res.detection_disparity is second and [t.det for t in res.targets] == ["brick"]


def test_a_shaded_side_in_the_darker_colour_of_its_plastic_pairs_with_its_top():
    """Bright red top, its side in shade classed dark red: the same chromaticity, one plastic; a
    touching orange brick at the same height is another plastic. Without the image two colours
    never pair."""
    from rapnet.perception.pipeline import fragment_pairs

    img = np.zeros((40, 60, 3), np.uint8)
    top, side, other = (np.zeros((40, 60), bool) for _ in range(3))
    top[10:20, 5:25] = True
    side[20:24, 5:25] = True     # below the top, in shade: the top's colour at 55 % of its light
    other[10:20, 25:35] = True   # touches the top
    img[top], img[side], img[other] = (30, 30, 200), (16, 16, 110), (20, 120, 230)
    ts = [_frag(1, "bright_red", top, 0.0096), _frag(2, "dark_red", side, 0.0080), _frag(3, "orange", other, 0.0096)]
    assert [(p.id, q.id) for p, q in fragment_pairs(ts, 0.003, img)] == [(1, 2)]
    assert fragment_pairs(ts, 0.003) == []
    ts[2].detection.colour = "bright_red"   # one colour pairs by name, whatever its chromaticity
    assert [(p.id, q.id) for p, q in fragment_pairs(ts, 0.003, img)] == [(1, 3), (1, 2)]


def test_a_shaded_side_below_its_top_pairs_with_it_and_a_lit_lower_brick_does_not():
    """A grey top at 9.6 mm and its side in shade, 5 mm lower (classed a darker colour): one brick.
    A lit brick of the same grey lying beside it on the floor, as low, is another brick; so is a dark
    piece larger than the top, or one lower than a brick's height."""
    from rapnet.perception.pipeline import fragment_pairs

    img = np.zeros((40, 80, 3), np.uint8)
    top, side, lit, deep = (np.zeros((40, 80), bool) for _ in range(4))
    top[10:20, 5:25] = True
    side[20:24, 5:25] = True     # below the top, at 40 % of its light
    lit[10:17, 25:35] = True     # beside the top, as bright
    deep[24:28, 5:25] = True     # below the side: 12 mm under the top
    img[top], img[side], img[lit], img[deep] = (150, 150, 150), (60, 60, 62), (150, 150, 150), (40, 40, 41)
    ts = [_frag(1, "light_bluish_grey", top, 0.0096), _frag(2, "dark_bluish_grey", side, 0.0046),
          _frag(3, "light_bluish_grey", lit, 0.0046)]
    assert [(p.id, q.id) for p, q in fragment_pairs(ts, 0.003, img)] == [(1, 2)]
    assert fragment_pairs(ts, 0.003) == []    # without the image: neither colour nor shade is known
    big = np.zeros((40, 80), bool)
    big[20:40, 5:25] = True
    img[big] = (60, 60, 62)
    assert fragment_pairs([ts[0], _frag(2, "dark_bluish_grey", big, 0.0046)], 0.003, img) == []
    assert fragment_pairs([ts[0], _frag(4, "dark_bluish_grey", side | deep, -0.0024)], 0.003, img) == []


def test_a_given_detection_disparity_is_read_over_the_same_reachable_depths(monkeypatch):
    """A caller that shares one detection disparity among locators (the localisation suite) gets
    what the locator finds with its own: the left columns no right pixel sees are the search
    range's, not the largest disparity the frame happens to hold."""
    import math
    from types import SimpleNamespace

    import rapnet.perception.pipeline as P
    from rapnet.types import StereoCalibration

    from .conftest import B, F, config_for
    from .test_geometry import _tray_disparity

    disp = _tray_disparity()
    disp[5, 5] = 200.0   # one wild guess, far beyond the reachable depths
    H, W = disp.shape
    calib = StereoCalibration.ideal(W, H, 2 * math.degrees(math.atan(W / 2 / F)), B)
    img = np.zeros((H, W, 3), np.uint8)
    loc = P.BrickLocator(config_for({"bright_red": (20, 20, 200)}), calib, "sad")
    monkeypatch.setattr(loc.det_matcher, "compute", lambda left, right, d0, d1: SimpleNamespace(data=disp))
    seen = []
    real = P.find_floor
    monkeypatch.setattr(P, "find_floor", lambda *a, **k: seen.append(k["invalid_left_px"]) or real(*a, **k))
    loc.locate(img, img)
    loc.locate(img, img, disp)
    assert seen == [loc._search_range(W)[1]] * 2


def test_a_tray_outline_that_is_no_rectangle_is_looked_at_again(monkeypatch):
    """Where the detection disparity shows one wall and a run on the table (a hull, no rectangle),
    the own full frame is taken when it shows two walls' rectangle, even though the first frame
    had detections in its hull."""
    import math
    from types import SimpleNamespace

    import rapnet.perception.pipeline as P
    from rapnet.types import StereoCalibration

    from .conftest import B, F, config_for
    from .test_geometry import TRAY, _two_wall_tray

    x0, y0, x1, y1 = TRAY
    second = _two_wall_tray()
    first = second.copy()
    first[:, x0:x0 + 6] = second[y0 + 20, x0 + 20]   # the left wall unmatched: floor
    first[y1 + 20:y1 + 24, 20:300] = second[y0 + 20, x0 + 2]  # a run on the table at the walls' height
    H, W = first.shape
    calib = StereoCalibration.ideal(W, H, 2 * math.degrees(math.atan(W / 2 / F)), B)
    img = np.zeros((H, W, 3), np.uint8)
    loc = P.BrickLocator(config_for({"bright_red": (20, 20, 200)}), calib, "census-sgm")
    monkeypatch.setattr(loc.matcher, "compute", lambda left, right, d0, d1: SimpleNamespace(data=second))
    monkeypatch.setattr(loc, "_detect", lambda left, right, rig, floor, disp: ["brick"])
    monkeypatch.setattr(loc, "_target", lambda tid, det, *a: SimpleNamespace(id=tid, det=det))
    monkeypatch.setattr(loc, "_merge_fragments", lambda targets, *a: targets)
    monkeypatch.setattr(loc, "_join_hidden", lambda targets, *a: targets)
    monkeypatch.setattr(loc, "_split_unknown", lambda targets, *a: targets)
    monkeypatch.setattr(P, "recoloured", lambda targets, *a: None)
    rig = P.Rig.from_calibration(calib)
    d1 = loc._search_range(W)[1]
    assert not P.find_floor(first, rig, 0.018, invalid_left_px=d1, tray_floor_m=0.006).rectangle
    res = loc.locate(img, img, first)
    assert res.detection_disparity is second and res.floor.rectangle


def test_colours_are_decided_again_under_the_gains_of_the_bricks_located_for_sure():
    """Bricks seen through a warm white balance, named by the detector with its gains over every
    blob: the gains of the ``ok`` targets alone (a distractor's or a wall piece's blob does not
    enter, nor does a located one the size model takes more likely for no brick) name each brick
    its plastic; an unknown colour stays unknown; with fewer than three sure bricks nothing
    changes."""
    from rapnet.perception.pipeline import recoloured
    from rapnet.perception.types import Detection, Target
    from rapnet.perception.detect import blob_box

    from .conftest import config_for

    palette = {"white": (242, 243, 242), "light_bluish_grey": (169, 165, 160), "bright_yellow": (55, 205, 242),
               "orange": (24, 138, 254), "bright_blue": (191, 85, 0), "bright_red": (9, 26, 201)}
    cfg = config_for(palette, cov=np.diag([40.0, 12.0, 12.0]))
    gains = np.array([0.8, 1.0, 1.2])   # B, G, R
    img = np.zeros((40, 200, 3), np.uint8)

    def target(tid, true, named, status=Status.OK, bgr=None):
        m = np.zeros(img.shape[:2], bool)
        m[5:35, 10 * tid:10 * tid + 8] = True
        img[m] = np.clip(np.asarray(bgr if bgr is not None else palette[true]) * gains, 0, 255).astype(np.uint8)
        return Target(tid, Detection(blob_box(m), named, mask=m), status)

    sure = [target(1, "white", "white"), target(2, "bright_yellow", "orange"), target(3, "bright_blue", "bright_blue"),
            target(4, "light_bluish_grey", "white"), target(5, "bright_red", "orange")]
    odd = [target(6 + i, None, "bright_blue", Status.UNKNOWN_SIZE, bgr=(250, 120, 60)) for i in range(4)]
    unknown = target(10, None, "unknown", bgr=(90, 200, 90))
    ts = sure + odd + [unknown]
    g = recoloured(ts, img, cfg)
    assert np.allclose(g, gains, rtol=0.08)
    assert [t.detection.colour for t in sure] == ["white", "bright_yellow", "bright_blue", "light_bluish_grey", "bright_red"]
    assert unknown.detection.colour == "unknown"
    # the odd blobs did not pull: the same gains without them
    five = ((1, "white", "white"), (2, "bright_yellow", "orange"), (3, "bright_blue", "bright_blue"),
            (4, "light_bluish_grey", "white"), (5, "bright_red", "orange"))
    assert np.array_equal(recoloured([target(*a) for a in five], img, cfg), g)
    # located as bricks, the odd blobs pull the gains; where the size model takes them more likely
    # for no brick, they do not
    as_bricks = [target(6 + i, None, "bright_blue", bgr=(250, 120, 60)) for i in range(4)]
    pulled = recoloured([target(*a) for a in five] + as_bricks, img, cfg)
    for t in as_bricks:
        t.extra["size_model_none_p"] = 0.6
    kept_out = recoloured([target(*a) for a in five] + as_bricks, img, cfg)
    assert not np.array_equal(pulled, g) and np.array_equal(kept_out, g)
    few = [target(1, "white", "light_bluish_grey"), target(2, "bright_yellow", "orange")]
    assert np.array_equal(recoloured(few, img, cfg), np.ones(3))
    assert [t.detection.colour for t in few] == ["light_bluish_grey", "orange"]


def test_a_located_brick_is_named_by_its_top_face_and_not_by_the_shaded_sides_in_its_mask():
    """A white brick whose mask is mostly its shaded sides (light bluish grey in shade): named by
    the whole mask's median it is grey; by the top face the localisation found, white. Its
    neighbours are named as before, with or without a top of their own."""
    from rapnet.perception.pipeline import recoloured
    from rapnet.perception.types import Detection, Target
    from rapnet.perception.detect import blob_box

    from .conftest import config_for

    palette = {"white": (242, 243, 242), "light_bluish_grey": (169, 165, 160), "bright_yellow": (55, 205, 242),
               "bright_blue": (191, 85, 0), "bright_red": (9, 26, 201)}
    cfg = config_for(palette, cov=np.diag([40.0, 12.0, 12.0]))
    img = np.zeros((40, 200, 3), np.uint8)

    def target(tid, colour, top_rows=None, side=None):
        m = np.zeros(img.shape[:2], bool)
        m[5:35, 20 * tid:20 * tid + 12] = True
        img[m] = palette[colour]
        extra = {}
        if top_rows is not None:
            top = np.zeros_like(m)
            top[5:5 + top_rows, 20 * tid:20 * tid + 12] = True
            if side is not None:
                img[m & ~top] = side
            extra["top_mask"] = top
        return Target(tid, Detection(blob_box(m), colour, mask=m), Status.OK, extra=extra)

    others = [target(1, "bright_yellow"), target(2, "bright_blue", 30), target(3, "bright_red")]
    white = target(4, "white", top_rows=12, side=(168, 166, 160))
    recoloured(others + [white], img, cfg)
    assert white.detection.colour == "white"
    assert [t.detection.colour for t in others] == ["bright_yellow", "bright_blue", "bright_red"]
    white.extra.pop("top_mask")
    recoloured(others + [white], img, cfg)
    assert white.detection.colour == "light_bluish_grey"


def _textured_pair(bricks, bridge=None):
    """(left, right, masks) of a fronto-parallel synthetic scene (textured, so SAD matches
    it), the right view painted from the left by each pixel's disparity. ``bridge``: a bool
    mask painted in the first brick's colour at its height (a few pixels that join two bricks
    across the gap between them, as blur and shade do)."""
    import cv2

    from .conftest import B, F, Z_FLOOR, synthetic_scene

    img, disp, masks = synthetic_scene(bricks)
    if bridge is not None:
        img[bridge] = bricks[0][0]
        disp[bridge] = F * B / (Z_FLOOR - bricks[0][5])
    rng = np.random.default_rng(1)
    img = np.clip(img.astype(int) + rng.integers(-25, 25, img.shape[:2] + (1,)), 0, 255).astype(np.uint8)
    H, W = disp.shape
    xs = np.arange(W)[None, :] - disp
    right = np.zeros_like(img)
    for y in range(H):
        order = np.argsort(disp[y])
        xr = np.round(xs[y, order]).astype(int)
        ok = (xr >= 0) & (xr < W)
        right[y, xr[ok]] = img[y, order[ok]]
    return img, right, masks


def test_a_target_of_no_size_that_is_two_bricks_of_one_colour_is_taken_as_both():
    """Two red bricks a stud apart, a 2x4 and a 2x2, joined by a few pixels across the gap: as one
    mask they fit no brick; cut at the join, they are the two bricks, each located. A single mask
    that no cut splits (a brick of a size the config lacks) keeps its UNKNOWN_SIZE."""
    import math

    from rapnet.perception.detect import blob_box
    from rapnet.perception.pipeline import BrickLocator
    from rapnet.perception.types import Detection
    from rapnet.types import StereoCalibration

    from .conftest import B, F, config_for

    red = (20, 20, 200)
    bricks = [(red, (-0.012, 0.0), 0.0318, 0.0158, 0.0, 0.0096), (red, (0.0195, 0.003), 0.0158, 0.0158, 0.0, 0.0096)]
    _, _, masks = _textured_pair(bricks)
    gap = np.zeros(masks.shape, bool)
    ys, xs = np.nonzero(masks == 2)
    gap[ys.min() + 4:ys.min() + 7, int(np.nonzero(masks == 1)[1].max()):xs.min() + 1] = True
    left, right, masks = _textured_pair(bricks, gap)
    H, W = masks.shape
    calib = StereoCalibration.ideal(W, H, 2 * math.degrees(math.atan(W / 2 / F)), B)
    cfg = config_for({"bright_red": red})
    loc = BrickLocator(cfg, calib, "sad")
    res = loc.locate(left, right)
    union = (masks > 0) | gap
    from rapnet.perception.geometry import Rig

    rig = Rig.from_calibration(calib)
    loc._roi_cache = {}
    whole = loc._target(1, Detection(blob_box(union), "bright_red", 1.0, mask=union), left, right, rig, res.floor,
                        res.detection_disparity)
    assert whole.status == Status.UNKNOWN_SIZE
    pieces = loc._split_unknown([whole], left, right, rig, res.floor, res.detection_disparity)
    assert sorted(t.detection.size for t in pieces) == ["2x2", "2x4"] and all(t.ok for t in pieces)
    assert len({t.id for t in pieces}) == 2
    for t in pieces:   # each piece is one brick's pixels
        ids, n = np.unique(masks[t.detection.mask], return_counts=True)
        assert n.max() > 0.9 * n.sum() and ids[np.argmax(n)] > 0

    long_one = dataclasses.replace(cfg, sizes=("1x2", "2x2"))   # no size the 2x4 could be
    loc2 = BrickLocator(long_one, calib, "sad")
    loc2._roi_cache = {}
    alone = masks == 1
    t = loc2._target(1, Detection(blob_box(alone), "bright_red", 1.0, mask=alone), left, right, rig, res.floor,
                     res.detection_disparity)
    assert t.status == Status.UNKNOWN_SIZE
    assert loc2._split_unknown([t], left, right, rig, res.floor, res.detection_disparity) == [t]


def test_hidden_pairs_are_pieces_of_one_colour_and_height_parted_by_a_higher_target():
    from rapnet.perception.pipeline import hidden_pairs

    m = np.zeros((40, 80), bool)
    a, b, over, low, far = m.copy(), m.copy(), m.copy(), m.copy(), m.copy()
    a[10:20, 5:20] = True
    b[10:20, 30:45] = True          # a's other end, past the brick lying across the middle
    over[5:25, 20:30] = True        # that brick: 10 mm higher
    far[30:38, 60:75] = True        # red too, at a's height, with floor between
    ts = [_frag(1, "red", a, 0.0096), _frag(2, "red", b, 0.0098), _frag(3, "blue", over, 0.0192),
          _frag(4, "red", far, 0.0096)]
    assert [(p.id, q.id) for p, q, _ in hidden_pairs(ts, 0.003)] == [(1, 2)]
    ts[2].extra["height_above_floor_m"] = 0.011   # the piece between is no higher: two bricks side by side
    assert hidden_pairs(ts, 0.003) == []
    ts[2].extra["height_above_floor_m"] = 0.0192
    ts[1].extra["height_above_floor_m"] = 0.015   # another height: another brick
    assert hidden_pairs(ts, 0.003) == []


def test_a_brick_parted_by_another_lying_across_it_is_taken_whole():
    """A red 2x6 with a blue 2x4 lying across its middle shows two red ends that each look like a
    2x2: joined, they are the 2x6, doubtful (its middle is hidden) and placed at its centre."""
    import math

    from rapnet.perception.pipeline import BrickLocator
    from rapnet.types import StereoCalibration

    from .conftest import B, F, config_for

    red, blue = (20, 20, 200), (200, 60, 20)
    bricks = [(red, (0.0, 0.0), 0.0478, 0.0158, 0.0, 0.0096), (blue, (0.0, 0.0), 0.0318, 0.0158, math.pi / 2, 0.0192)]
    left, right, masks = _textured_pair(bricks)
    H, W = masks.shape
    calib = StereoCalibration.ideal(W, H, 2 * math.degrees(math.atan(W / 2 / F)), B)
    loc = BrickLocator(config_for({"bright_red": red, "bright_blue": blue}), calib, "sad")
    res = loc.locate(left, right)
    reds = [t for t in res.targets if t.detection.colour == "bright_red"]
    assert len(reds) == 1, [(t.detection.size, t.status) for t in reds]
    t, = reds
    assert t.ok and t.detection.size == "2x6" and "parted by a higher one" in t.doubt
    assert t.visible_fraction < 0.8
    alone = loc.locate(*_textured_pair(bricks[:1])[:2]).targets   # the same brick with nothing over it
    assert [a.detection.size for a in alone] == ["2x6"]
    assert np.linalg.norm(t.centre_cam_m - alone[0].centre_cam_m) < 0.001
    blues = [t for t in res.targets if t.detection.colour == "bright_blue"]
    assert [b.detection.size for b in blues] == ["2x4"] and not blues[0].doubt
