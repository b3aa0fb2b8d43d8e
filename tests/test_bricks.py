import pytest

from rapnet.bricks import BRICK_H_M, PITCH_M, PLAY_M, body_m, studs


def test_a_size_names_its_studs_either_way_round():
    assert studs("2x4") == studs("4x2") == (4, 2)
    assert studs("1x1") == (1, 1)


def test_a_body_is_its_pitches_less_the_play_by_one_brick_height():
    for size in ("1x2", "2x2", "2x4", "1x4", "2x6"):
        nx, ny = studs(size)
        assert body_m(size) == pytest.approx((nx * PITCH_M - PLAY_M, ny * PITCH_M - PLAY_M, BRICK_H_M))
    assert body_m("2x4") == pytest.approx((0.0318, 0.0158, 0.0096))


def test_the_renderer_and_the_localisation_measure_the_same_bricks():
    from rapnet.perception.localise import brick_faces
    from rapnet.render.bin import brick_dims

    for size in ("1x2", "2x4", "2x6"):
        long_m, short_m, h = body_m(size)
        assert brick_dims(size)[2].tolist() == pytest.approx([long_m, short_m, h])
        assert brick_faces(size)[0] == pytest.approx((long_m, short_m, h))   # upright first
