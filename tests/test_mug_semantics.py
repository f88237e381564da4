"""ImageNet features see mugs on our renders: the head camera's crop of the
pour.yaml mug has a mug/cup class in EfficientNet-Lite0's top 5."""

import numpy as np
import pytest

from drake_objattn.diagram import MakeObjAttnDiagram
from drake_objattn.scenario import load_scenario
from drake_objattn.simulate import render_now
from drake_objattn.perception.backbone import classify, load_efficientnet_lite0

from conftest import DIAGRAMS

MUG_OR_CUP = {504: "coffee mug", 968: "cup", 647: "measuring cup"}


def label_crop(rgb, label, value, *, margin=1.25):
    ys, xs = np.nonzero(label == value)
    assert xs.size, f"label {value} is not in the image"
    cx, cy = (xs.min() + xs.max()) / 2, (ys.min() + ys.max()) / 2
    half = max(xs.max() - xs.min(), ys.max() - ys.min()) / 2 * margin
    x0, x1 = int(max(0, cx - half)), int(min(rgb.shape[1], cx + half + 1))
    y0, y1 = int(max(0, cy - half)), int(min(rgb.shape[0], cy + half + 1))
    return rgb[y0:y1, x0:x1]


@pytest.fixture(scope="module")
def model():
    return load_efficientnet_lite0()


@pytest.mark.parametrize("seed", [0, 7])
def test_pour_mug_crop_is_a_mug_for_imagenet(model, seed):
    scenario = load_scenario(filename=DIAGRAMS / "pour.yaml")
    scenario.random_seed = seed
    station = MakeObjAttnDiagram(scenario)
    rgb, label = render_now(station, station.diagram.CreateDefaultContext())
    crop = label_crop(rgb, label, int(station.world.objects["mug"].body.index()))
    top5 = [c for c, _ in classify(model, crop, topk=5)]
    assert MUG_OR_CUP.keys() & set(top5), f"top 5 {top5} has no mug/cup class"


def test_an_orange_is_not_a_mug(model):
    """The check above can fail: a fruit crop does not classify as a mug."""
    scenario = load_scenario(text="held: {kind: none}\n"
                                  "objects: [{name: orange, kind: fruit, variant: orange, xy_yaw: [0.66, -0.17, 0]}]")
    station = MakeObjAttnDiagram(scenario)
    rgb, label = render_now(station, station.diagram.CreateDefaultContext())
    crop = label_crop(rgb, label, int(station.world.objects["orange"].body.index()))
    top1 = classify(model, crop, topk=1)[0][0]
    assert top1 not in MUG_OR_CUP
