"""The tower, its presets, and the equality of patch and full-image modes."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from rapnet.errors import ConfigError, ShapeError
from rapnet.nets import PRESETS, LuoNet, get_preset, prepare_image, tower_flops


def _trained_like(net: LuoNet, seed: int = 0) -> LuoNet:
    """Give batch norm non-trivial running statistics, then switch to eval mode."""
    g = torch.Generator().manual_seed(seed)
    for m in net.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            m.running_mean.copy_(torch.randn(m.num_features, generator=g) * 0.1)
            m.running_var.copy_(torch.rand(m.num_features, generator=g) + 0.5)
            m.weight.data.copy_(torch.rand(m.num_features, generator=g) + 0.5)
            m.bias.data.copy_(torch.randn(m.num_features, generator=g) * 0.1)
    return net.eval()


@pytest.mark.parametrize("name,rf", [("luo9", 9), ("luo9n", 9), ("luo19", 19), ("luo19n", 19), ("luo29", 29), ("luo37", 37)])
def test_receptive_fields(name, rf):
    assert PRESETS[name].receptive_field == rf
    net = LuoNet(name)
    # unpadded tower: an R x R patch gives exactly one feature
    out = net.eval().features_valid(torch.zeros(1, 1, rf, rf))
    assert out.shape == (1, PRESETS[name].channels, 1, 1)


def test_layers_bn_relu_but_last():
    net = LuoNet("luo9")
    kinds = [type(m).__name__ for m in net.tower]
    assert kinds == ["Conv2d", "BatchNorm2d", "ReLU"] * 3 + ["Conv2d"]
    assert all(m.padding == (0, 0) for m in net.tower if isinstance(m, torch.nn.Conv2d))


def test_narrow_is_about_four_times_cheaper():
    ratio = tower_flops(PRESETS["luo9"], 480, 640) / tower_flops(PRESETS["luo9n"], 480, 640)
    assert 3.5 < ratio < 4.0
    # the figure in DESIGN.md: about 68 GFLOP per 640x480 image for luo9
    assert abs(tower_flops(PRESETS["luo9"], 480, 640) / 1e9 - 68.0) < 1.0


@pytest.mark.parametrize("name", ["luo9n", "luo19", "luo9s+local7"])
def test_full_image_equals_patch_mode(name):
    torch.manual_seed(0)
    base, _, local = name.partition("+local")
    net = _trained_like(LuoNet(get_preset(base, local_norm=int(local)) if local else base))
    r, half = net.receptive_field, net.preset.half
    h, w, nd = 10, 14, 5
    img_l, img_r = torch.randn(1, 1, h, w), torch.randn(1, 1, h, w)
    with torch.no_grad():
        fl, fr = net(img_l), net(img_r)
        assert fl.shape == (1, net.preset.channels, h, w)
        pl = torch.nn.functional.pad(img_l, (half,) * 4)
        pr = torch.nn.functional.pad(img_r, (half + nd - 1, half, half, half))
        for y, x in [(0, 0), (4, 7), (h - 1, w - 1), (3, nd - 1)]:
            left = pl[:, :, y:y + r, x:x + r]
            # strip whose last window is d = 0: right padded columns x .. x + r + nd - 2
            right = pr[:, :, y:y + r, x:x + r + nd - 1]
            s = net.patch_scores(left, right)[0]
            for d in range(nd):
                want = torch.dot(fl[0, :, y, x], fr[0, :, y, x - d]) if x - d >= 0 else None
                if want is not None:
                    assert torch.allclose(s[d], want, rtol=1e-4, atol=1e-4)
            # the feature itself is identical in both modes
            f_patch = net.features_valid(left)[0, :, 0, 0]
            assert torch.allclose(f_patch, fl[0, :, y, x], atol=1e-5)


def test_normalized_features_have_fixed_norm():
    net = LuoNet(get_preset("luo9n", normalize=True, temperature=0.25)).eval()
    f = net(torch.randn(1, 1, 12, 12))
    assert torch.allclose(f.norm(dim=1), torch.full((1, 12, 12), 2.0), atol=1e-5)


def test_local_norm_grows_the_window_and_ignores_offset_and_gain():
    pr = get_preset("luo9s", local_norm=7)
    assert pr.receptive_field == 15 and pr.half == 7
    net = _trained_like(LuoNet(pr))
    assert [type(m).__name__ for m in net.tower][:2] == ["LocalNorm", "Conv2d"]
    g = torch.Generator().manual_seed(1)
    x = torch.randn(1, 1, 30, 30, generator=g) * 3.0  # local std ~3 >> eps
    with torch.no_grad():
        f = net.features_valid(x)
        assert torch.allclose(net.features_valid(x + 5.0), f, atol=1e-4)  # offset: exact
        assert torch.allclose(net.features_valid(2.0 * x), f, atol=2e-2)  # gain: up to eps
        plain = _trained_like(LuoNet("luo9s")).features_valid(x)
        assert not torch.allclose(_trained_like(LuoNet("luo9s")).features_valid(2.0 * x), plain, atol=1e-2)
    with pytest.raises(ConfigError, match="local_norm"):
        get_preset("luo9s", local_norm=4)
    with pytest.raises(ConfigError, match="local_eps"):
        get_preset("luo9s", local_norm=7, local_eps=0.0)


def test_local_norm_can_keep_the_global_input_beside():
    """local_keep: two channels into the first convolution, the global one the centre crop."""
    from rapnet.nets.luo import LocalNorm

    x = torch.randn(2, 1, 12, 14)
    both = LocalNorm(5, 0.02, keep=True)(x)
    assert both.shape == (2, 2, 8, 10)
    assert torch.equal(both[:, :1], x[:, :, 2:-2, 2:-2])
    assert torch.allclose(both[:, 1:], LocalNorm(5, 0.02)(x))
    pr = get_preset("luo9s", local_norm=5, local_eps=0.02, local_keep=True)
    net = _trained_like(LuoNet(pr))
    assert net.tower[1].in_channels == 2 and pr.receptive_field == 13
    assert net.features_valid(torch.randn(1, 1, 13, 13)).shape == (1, 16, 1, 1)


def test_bad_inputs():
    net = LuoNet("luo9").eval()
    with pytest.raises(ShapeError, match=r"expected \(B, 1, H, W\)"):
        net.patch_scores(torch.zeros(1, 3, 9, 9), torch.zeros(1, 1, 9, 12))
    with pytest.raises(ShapeError, match="patch mode needs"):
        net.patch_scores(torch.zeros(1, 1, 11, 11), torch.zeros(1, 1, 11, 14))
    with pytest.raises(ConfigError, match="unknown network preset"):
        LuoNet("luo7")
    with pytest.raises(ConfigError, match="odd"):
        get_preset("luo9", kernels=(3, 4))
    with pytest.raises(ConfigError, match="unknown preset fields"):
        get_preset("luo9", depth=3)


def test_prepare_image_normalises():
    img = (np.arange(60, dtype=np.uint8).reshape(5, 12) * 3)
    x = prepare_image(img)
    assert x.shape == (1, 1, 5, 12) and x.dtype == torch.float32
    assert abs(float(x.mean())) < 1e-5 and abs(float(x.std(unbiased=False)) - 1) < 1e-4
    bgr = np.stack([img] * 3, axis=2)
    assert torch.allclose(prepare_image(bgr), x, atol=1e-4)
    assert prepare_image(bgr, 3).shape == (1, 3, 5, 12)


def test_domain_norm_replaces_batch_norm_and_keeps_no_statistics_of_its_training():
    from rapnet.nets.luo import DomainNorm

    pr = get_preset("luo9s", domain_norm=True)
    net = LuoNet(pr)
    kinds = [type(m).__name__ for m in net.tower]
    assert kinds == ["Conv2d", "DomainNorm", "ReLU"] * 3 + ["Conv2d"]
    g = torch.Generator().manual_seed(2)
    x = torch.randn(1, 1, 24, 30, generator=g)
    with torch.no_grad():
        train_f = net.train()(x)
        assert torch.allclose(net.eval()(x), train_f)   # nothing carried between batches
        plain = LuoNet("luo9s").eval()
        plain.train()(3.0 * x + 1.0)   # batch norm's running statistics move with what it saw
        assert not torch.allclose(plain.eval()(x), LuoNet("luo9s").eval()(x))
    norm = DomainNorm(3)
    y = torch.randn(2, 3, 6, 7, generator=g)
    assert torch.allclose(norm(5.0 * y + 2.0), norm(y), atol=1e-4)   # a layer's gain and offset per channel
    assert not get_preset("luo9s").domain_norm


def test_census_input_reads_each_neighbour_against_the_centre_and_ignores_an_offset():
    from rapnet.nets.luo import SoftCensus

    pr = get_preset("luo9s", census_input=7, kernels=(1, 3, 3, 3))
    assert pr.receptive_field == 13 and pr.first_channels == 48
    # the census as the dense 7x7 convolution it exports as, then the 1x1 and three 3x3 layers
    assert tower_flops(pr, 10, 10) == 2 * 100 * (49 * 48 + 48 * 16 + 3 * 9 * 16 * 16)
    net = _trained_like(LuoNet(pr))
    assert [type(m).__name__ for m in net.tower][:2] == ["SoftCensus", "Conv2d"]
    assert net.tower[1].in_channels == 48 and "tower.0.kernel" not in net.state_dict()  # derived, not stored
    g = torch.Generator().manual_seed(4)
    x = torch.randn(1, 1, 30, 30, generator=g) * 0.02   # texture about one grey level deep
    with torch.no_grad():
        f = net.features_valid(x)
        assert f.shape == (1, 16, 18, 18)
        assert torch.allclose(net.features_valid(x + 3.0), f, atol=1e-4)   # an offset: exact
    c = SoftCensus(3, 0.05)(x)
    assert c.shape == (1, 8, 28, 28) and float(c.abs().max()) <= 1.0
    # channel 0 is the top-left neighbour minus the centre, over sigma, clipped
    ref = ((x[0, 0, :-2, :-2] - x[0, 0, 1:-1, 1:-1]) / 0.05).clamp(-1, 1)
    assert torch.allclose(c[0, 0], ref, atol=1e-6)
    big = c.abs() >= 0.1   # a gain of 10 takes these to full weight, their sign kept: census's bits
    assert torch.equal(SoftCensus(3, 0.05)(10.0 * x)[big], torch.sign(c[big]))
    assert torch.equal(SoftCensus(3, 1e-6)(x), torch.sign(c))   # a vanishing sigma is census itself
    two = SoftCensus(3, 0.05, channels=2)(torch.cat([x, -x], 1))
    assert two.shape == (1, 16, 28, 28) and torch.allclose(two[:, 8:], -two[:, :8], atol=1e-6)
    for bad in ({"census_input": 4}, {"census_input": 1}, {"census_input": 5, "local_norm": 7},
                {"census_input": 5, "census_sigma": 0.0}):
        with pytest.raises(ConfigError, match="census"):
            get_preset("luo9s", **bad)
