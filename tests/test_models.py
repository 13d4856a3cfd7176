import pytest
import torch

from dfsu.core.backbones import efficientnet_lite0_imagenet, lite0_imagenet_state
from dfsu.paper.models import build_model


def _conv(cin, cout, k):
    return cin * cout * k * k + cout


def _fc(cin, cout):
    return cin * cout + cout


# Chatfield et al. 2014, Table 1, with a 12-way fc8
VGG_F = (
    _conv(3, 64, 11)
    + _conv(64, 256, 5)
    + 3 * _conv(256, 256, 3)
    + _fc(256 * 6 * 6, 4096)
    + _fc(4096, 4096)
    + _fc(4096, 12)
)
VGG_S = (
    _conv(3, 96, 7)
    + _conv(96, 256, 5)
    + _conv(256, 512, 3)
    + 2 * _conv(512, 512, 3)
    + _fc(512 * 6 * 6, 4096)
    + _fc(4096, 4096)
    + _fc(4096, 12)
)


@pytest.mark.parametrize(
    "name, params, conv5",
    [
        ("vgg_f", VGG_F, (256, 13, 13)),
        ("vgg_s", VGG_S, (512, 18, 18)),
    ],
)
def test_vgg_layers_and_parameter_counts_match_the_paper(name, params, conv5):
    model = build_model(name)
    assert sum(p.numel() for p in model.parameters()) == params
    convs = [m for m in model.trunk if isinstance(m, torch.nn.Conv2d)]
    assert len(convs) == 5 and len(model.head[1:]) > 0
    first = convs[0]
    if name == "vgg_f":
        assert (first.out_channels, first.kernel_size, first.stride) == (64, (11, 11), (4, 4))
    else:
        assert (first.out_channels, first.kernel_size, first.stride) == (96, (7, 7), (2, 2))
    with torch.no_grad():
        features = model.trunk(torch.zeros(1, 3, 224, 224))
        assert tuple(features.shape[1:]) == conv5
        assert tuple(model.crop_pool(features).shape[1:]) == (conv5[0], 6, 6)  # pool5 6x6
        assert model(torch.zeros(2, 3, 224, 224)).shape == (2, 12)


def test_lite0_key_map_loads_every_tensor():
    import timm

    state = lite0_imagenet_state()
    target = timm.create_model("tf_efficientnet_lite0", pretrained=False).state_dict()
    expected = {k for k in target if not k.endswith("num_batches_tracked")}
    assert set(state) == expected and len(state) == 247
    assert all(state[k].shape == target[k].shape for k in state)


def test_lite0_recognises_the_coffee_photo():
    from skimage import data

    model = efficientnet_lite0_imagenet()
    image = torch.tensor(data.coffee()).permute(2, 0, 1).float()[None] / 255
    x = torch.nn.functional.interpolate(image, size=(224, 224), mode="bilinear", antialias=True)
    with torch.no_grad():
        top5 = model((x - 0.5) / 0.5).topk(5).indices[0].tolist()
    assert {967, 968, 504} & set(top5), top5  # espresso, cup, coffee mug


@pytest.mark.parametrize("name", ["small", "efficientnet_lite0"])
def test_crop_and_shared_paths_share_the_head(name):
    model = build_model(name, pretrained=False).eval()
    boxes = torch.tensor([[0.0, 0.0, 64.0, 64.0], [10.0, 20.0, 90.0, 100.0]])
    with torch.no_grad():
        shared = model.classify_regions(torch.rand(3, 120, 160), boxes)
        crops = model(torch.rand(2, 3, model.crop_size, model.crop_size))
    assert shared.shape == crops.shape == (2, 12)
    groups = model.parameter_groups(0.005, 0.05)
    assert groups[1]["lr"] == 0.05 and len(groups[1]["params"]) == 2  # fc8 weight and bias


def test_unknown_backbone():
    with pytest.raises(ValueError, match="expected one of"):
        build_model("resnet9000")
