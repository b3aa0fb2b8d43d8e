import cv2
import numpy as np

from rapnet.calib.synthetic import SyntheticRig, pixel_rays, render_board_view


def test_rays_reproject_to_pixels():
    c = SyntheticRig.default(64, 48).calib
    rays = pixel_rays(c.K1, c.D1, c.image_size, 2)
    assert rays.shape == (48, 64, 4, 2)
    pts = np.concatenate([rays.reshape(-1, 2), np.ones((rays.size // 2, 1))], axis=1)
    back = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), c.K1, c.D1)[0].reshape(48, 64, 4, 2)
    v, u = np.mgrid[0:48, 0:64]
    np.testing.assert_allclose(back.mean(axis=2)[..., 0], u, atol=1e-6)
    np.testing.assert_allclose(back.mean(axis=2)[..., 1], v, atol=1e-6)


def test_render_frontal_board_pattern(board):
    # A frontal board 0.5 m away seen by an ideal 100 px camera: one square is 4 px.
    K = np.array([[100.0, 0, 31.5], [0, 100.0, 23.5], [0, 0, 1]])
    rays = pixel_rays(K, np.zeros(5), (64, 48), 4)
    t = np.array([-0.08, -0.05, 0.5])
    img = render_board_view(rays, np.eye(3), t, board, blur_sigma=0, noise_sigma=0)
    # Square (a, b) = (0, 0) (x, y in [0, 0.02) m on the board) is black: (a + b) even.
    u, v = 100 * (0.01 - 0.08) / 0.5 + 31.5, 100 * (0.01 - 0.05) / 0.5 + 23.5
    assert img[int(round(v)), int(round(u))] < 30
    assert img[int(round(v)), int(round(u + 4))] > 200  # the next square is white
    assert img[0, 0] == round(0.4 * 255)  # background outside the board

