from rapnet.bench.rectify import bench_rectification, main


def test_bench_small(capsys):
    res = bench_rectification(160, 120, channels=1, repeat=2, batch=2)
    for key in ("maps_ms", "cv2_uint8_ms", "cv2_float32_ms", "kornia_float32_ms", "kornia_float64_ms",
                "kornia_float32_batch_ms"):
        assert res[key] > 0
    assert res["max_diff_float64"] < 1e-3 and res["max_diff_float32"] < 1e-2
    assert main(["--size", "96x72", "--repeat", "1"]) == 0
    assert "kornia vs cv2" in capsys.readouterr().out
