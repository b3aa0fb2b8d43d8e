import numpy as np
import pytest

from rapnet.errors import ShapeError, ValueRangeError
from rapnet.perception.geometry import plane_height
from rapnet.perception.workspace import Workspace, known_floor

from .conftest import B, CX, CY, F, Z_FLOOR


def _down(ws: Workspace, dx=0.0) -> np.ndarray:
    """A camera Z_FLOOR above the tray's floor centre (shifted by dx along base x), looking straight down."""
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [ws.centre[0] + dx, ws.centre[1], ws.floor_z + Z_FLOOR]
    return T


@pytest.fixture
def ws():
    return Workspace(np.array([0.235, 0.0, 0.0]), np.array([0.15, 0.10]), floor_thickness=0.006)


def test_floor_plane_gives_heights_above_the_known_floor(ws):
    T = _down(ws)
    n, c = ws.floor_plane_cam(T)
    assert c > 0 and np.allclose(n, [0, 0, -1]) and c == pytest.approx(Z_FLOOR)
    # points given in the base frame, taken into the camera frame
    base = np.array([[0.2, 0.03, 0.006], [0.25, -0.02, 0.016]])
    cam = (base - T[:3, 3]) @ T[:3, :3]
    assert np.allclose(plane_height(cam, (n, c)), [0.0, 0.010], atol=1e-9)


def test_floor_plane_of_a_tilted_camera(ws):
    a = np.radians(30)
    T = _down(ws)
    Rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    T[:3, :3] = T[:3, :3] @ Rx
    plane = ws.floor_plane_cam(T)
    p = np.array([0.21, 0.01, ws.floor_z + 0.0096])   # a brick's top 9.6 mm above the floor
    assert plane_height((p - T[:3, 3]) @ T[:3, :3], plane) == pytest.approx(0.0096, abs=1e-9)


def test_region_is_the_tray_floor_inside_the_walls(rig, ws):
    H, W = 240, 320
    region = ws.region(_down(ws), rig, (H, W))
    assert region[int(CY), int(CX)]
    # the floor's x extent (base x = camera x) is 150 mm -> F * 0.15 / Z = 150 px less the margins
    row = np.flatnonzero(region[int(CY)])
    inner_px = F * (0.15 - 2 * ws.margin) / Z_FLOOR
    # the wall tops (18 mm nearer the camera) enclose the floor rectangle seen from straight above
    assert abs(len(row) - inner_px) <= 2
    col = np.flatnonzero(region[:, int(CX)])
    assert abs(len(col) - F * (0.10 - 2 * ws.margin) / Z_FLOOR) <= 2
    # seen from the side, the near wall's top hides part of the floor: the region shrinks on that side
    shifted = ws.region(_down(ws, dx=0.2), rig, (H, W))
    assert shifted.sum() < region.sum()


def test_known_floor_heights_from_a_disparity(rig, ws):
    disp = np.full((240, 320), F * B / Z_FLOOR, np.float32)
    disp[100:110, 150:170] = F * B / (Z_FLOOR - 0.0096)
    disp[0:5, 0:5] = np.nan
    fl = known_floor(ws, _down(ws), rig, disp)
    assert fl.known and fl.tray_found
    assert abs(float(fl.height[105, 160]) - 0.0096) < 1e-6 and abs(float(fl.height[50, 50])) < 1e-6
    assert np.isnan(fl.height[2, 2])


def test_bad_workspaces_are_refused(rig, ws):
    with pytest.raises(ShapeError):
        Workspace(np.zeros(2), np.ones(2))
    with pytest.raises(ValueRangeError):
        Workspace(np.zeros(3), np.array([0.003, 0.1]))
    T = _down(ws)
    T[2, 3] = ws.floor_z - 0.1  # the camera under the floor, looking down: the tray is behind it
    with pytest.raises(ValueRangeError):
        ws.region(T, rig, (240, 320))


def test_from_cell_takes_the_cells_tray():
    from rapnet.arm.cell import load_cell

    cell = load_cell()
    ws = Workspace.from_cell(cell)
    assert np.allclose(ws.centre, cell.tray_centre) and np.allclose(ws.inner, cell.tray_inner)
    assert ws.floor_z == pytest.approx(cell.tray_centre[2] + 0.006)


def test_inside_adds_the_walls_inner_faces_to_the_region(rig, ws):
    H, W = 240, 320
    for T in (_down(ws), _down(ws, dx=0.2)):
        region, inside = ws.region(T, rig, (H, W)), ws.inside(T, rig, (H, W))
        assert np.all(inside[region]) and inside.sum() > region.sum()
    # seen from the side, the far wall's inner face lies beyond the floor's edge in the image
    T = _down(ws, dx=0.2)
    region, inside = ws.region(T, rig, (H, W)), ws.inside(T, rig, (H, W))
    fl = known_floor(ws, T, rig, np.full((H, W), F * B / Z_FLOOR, np.float32))
    assert np.array_equal(fl.inside, inside) and (inside & ~region).sum() > 0.1 * region.sum()
