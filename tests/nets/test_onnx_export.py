"""ONNX export: one self-contained file, dynamic size, metadata, checked against torch."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from rapnet.errors import ModelError  # noqa: E402
from rapnet.nets.luo import prepare_image  # noqa: E402
from rapnet.nets.onnx_export import export_onnx, verification_images, verify_onnx  # noqa: E402
from rapnet.nets.weights import save_weights  # noqa: E402

REPO = Path(__file__).resolve().parents[2]

from rapnet_tests_onnx_nets import make_net  # noqa: E402  (registered by tests/conftest.py)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    net = make_net("luo9n", seed=1)
    folder = tmp_path_factory.mktemp("export")
    path = export_onnx(net, folder / "m.onnx", info={"epochs": 3})
    return net, path, folder


def test_single_file_with_metadata(exported):
    import onnx

    net, path, folder = exported
    assert [p.name for p in folder.iterdir()] == ["m.onnx"]  # no external data, no temp left
    model = onnx.load(str(path))
    assert all(t.data_location == onnx.TensorProto.DEFAULT for t in model.graph.initializer)
    meta = {p.key: p.value for p in model.metadata_props}
    assert json.loads(meta["preset"])["name"] == "luo9n"
    assert (meta["receptive_field"], meta["channels"], meta["in_channels"]) == ("9", "32", "1")
    assert json.loads(meta["info"]) == {"epochs": 3} and meta["variant"] == "fp32"
    dims = [d.dim_param for d in model.graph.input[0].type.tensor_type.shape.dim]
    assert dims == ["batch", "", "height", "width"]


@pytest.mark.parametrize("h,w", [(9, 9), (17, 40), (64, 33), (120, 161)])
def test_parity_several_sizes(exported, h, w):
    import onnxruntime as ort

    net, path, _ = exported
    img = np.random.default_rng(h * w).integers(0, 256, (h, w), dtype=np.uint8)
    x = prepare_image(img)
    with torch.no_grad():
        ref = net(x).numpy()
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    got = sess.run(None, {"image": x.numpy()})[0]
    assert got.shape == (1, 32, h, w)
    assert np.abs(got - ref).max() < 1e-4


def test_verify_on_real_images(exported, shared_stereo):
    net, path, _ = exported
    rows = verify_onnx(net, path, verification_images(shared_stereo, limit=1))
    assert len(rows) == 4 and max(r["max_abs_diff"] for r in rows) < 1e-4


def test_verify_fails_loudly_on_other_weights(exported):
    _, path, _ = exported
    other = make_net("luo9n", seed=2)
    with pytest.raises(ModelError, match="differ from torch"):
        verify_onnx(other, path, verification_images(None))


def test_program_exit_codes(tmp_path):
    sys.path.insert(0, str(REPO / "export"))
    import export_onnx as program

    w = tmp_path / "w.safetensors"
    save_weights(w, make_net("luo9n", seed=3), info={"note": "x"})
    assert program.main(["--checkpoint", str(w), "--out", str(tmp_path / "a.onnx"), "--data", str(tmp_path)]) == 0
    assert (tmp_path / "a.onnx").is_file()
    cut = tmp_path / "cut.safetensors"
    cut.write_bytes(w.read_bytes()[:100])
    assert program.main(["--checkpoint", str(cut), "--out", str(tmp_path / "b.onnx")]) == 2
    assert not (tmp_path / "b.onnx").exists()


@pytest.mark.slow
def test_fp16_and_int8_variants(tmp_path):
    from rapnet.nets.onnx_export import export_checkpoint

    w = tmp_path / "w.safetensors"
    save_weights(w, make_net("luo9n", seed=4))
    rep = export_checkpoint(w, tmp_path / "m.onnx", None, fp16=True, int8=True)
    assert set(rep["variants"]) == {"fp32", "fp16", "int8"}
    rows = {r["variant"]: r for r in rep["table"]}
    assert rows["fp32"]["max_abs_diff"] < 1e-4
    assert rows["fp16"]["rel_diff"] < 1e-2  # fp16 weights: about 3 decimal digits
    assert rows["int8"]["seconds"] > 0


@pytest.mark.parametrize("over,size", [({"domain_norm": True}, 9),
                                       ({"census_input": 5, "kernels": (1, 3, 3, 3)}, 11)],
                         ids=["domain-norm", "census-input"])
def test_a_tower_variant_exports_and_matches_torch(tmp_path, over, size):
    """Domain normalisation and the soft census export, and the runtime pads by the window
    the whole tower reads (the census's too)."""
    import onnxruntime as ort

    from rapnet.nets import LuoNet, get_preset
    from rapnet.runtime.session import FeatureModel

    torch.manual_seed(3)
    net = LuoNet(get_preset("luo9s", **over)).eval()
    path = export_onnx(net, tmp_path / "variant.onnx")
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    for h, w in ((size, size), (40, 57)):
        x = prepare_image(np.random.default_rng(h).integers(0, 256, (h, w), dtype=np.uint8))
        with torch.no_grad():
            ref = net(x).numpy()
        assert ref.shape == (1, 16, h, w)
        assert np.abs(sess.run(None, {"image": x.numpy()})[0] - ref).max() < 1e-4
    assert FeatureModel(path).receptive_field == size
