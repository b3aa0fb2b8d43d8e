"""The colour-rule bench: each rule replayed on the same two opinions, scored against the switch."""

import pytest

from rapnet.bench.colour_rules import frame_opinions, main, replay, rule_names
from rapnet.perception.config import PerceptionConfig

CLASSES = ("black", "white", "tan")


def _records():
    return [
        # the model leans to black, the classifier is sure of white: the switch takes black
        {"truth": "white", "final": "black", "p": [0.6, 0.4, 0.0], "q": [0.1, 0.8, 0.1]},
        # the model is sure of tan, the classifier leans to white: both rules take tan
        {"truth": "tan", "final": "tan", "p": [0.0, 0.1, 0.9], "q": [0.1, 0.5, 0.4]},
        # the model is sure and right, the classifier sure and wrong: pooled evenly, the classifier wins
        {"truth": "black", "final": "black", "p": [0.8, 0.2, 0.0], "q": [0.01, 0.99, 0.0]},
        # a target the model did not read keeps its colour under every rule
        {"truth": "tan", "final": "tan", "p": None, "q": None},
    ]


def test_each_rule_is_scored_on_the_same_opinions_against_the_switch():
    out = replay(_records(), CLASSES, 0.5, [0.5, 0.9])
    assert out["bricks"] == 4 and out["configured"] == pytest.approx(0.75)
    assert out["switch"] == {"colour_accuracy": 0.75, "gained": 0, "lost": 0}
    assert out["pooled 0.5"] == {"colour_accuracy": 0.75, "gained": 1, "lost": 1}
    assert out["pooled 0.9"] == {"colour_accuracy": 0.75, "gained": 0, "lost": 0}   # the model's plastics, as the switch
    # at 0.7 the switch leaves the first to the classifier (white, right) and keeps the others
    assert replay(_records(), CLASSES, 0.7, [0.5])["switch"]["colour_accuracy"] == pytest.approx(1.0)
    assert rule_names([0.5, 0.9]) == ["switch", "pooled 0.5", "pooled 0.9"]
    assert replay([], CLASSES, 0.5, [0.5])["switch"]["colour_accuracy"] is None


def test_no_colour_model_or_classifier_gives_no_opinions():
    assert frame_opinions([], None, PerceptionConfig(), None) == {}


@pytest.mark.parametrize("argv", [["--weights", "0.5,1.2"], ["--weights", "half"], ["--seeds", "0"]])
def test_bad_arguments_are_a_clear_error(argv, capsys):
    with pytest.raises(SystemExit):
        main(argv)
    assert "expected" in capsys.readouterr().err
