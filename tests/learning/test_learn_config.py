"""LearnConfig / FusionConfig (wbc/config/learning.py): the fit options, validated like
every configuration (file, field, value)."""

from __future__ import annotations

from pathlib import Path

import pytest

from wbc.config import load_model
from wbc.config.base import Strict
from wbc.config.learning import FusionConfig, LearnConfig
from wbc.errors import ConfigError


def test_schemas_derive_from_the_one_strict_base_and_are_reexported() -> None:
    import wbc.learning as learning

    assert issubclass(LearnConfig, Strict) and issubclass(FusionConfig, Strict)
    assert learning.LearnConfig is LearnConfig and learning.FusionConfig is FusionConfig
    cfg = LearnConfig()
    assert (cfg.tail, cfg.tail_weight, cfg.overlap, cfg.approximator) == (0.5, 100.0, 0.5, "rbfn")
    assert (cfg.fusion.hold, cfg.fusion.anchor, cfg.fusion.n_components) == (0.02, 0.1, "bic")


def test_a_learning_yaml_loads(tmp_path: Path) -> None:
    p = tmp_path / "learn.yaml"
    p.write_text("n_basis: 20\napproximator: lwr\ntail: 0.3\ntail_weight: 10\n"
                 "ridge: 1.0e-8\nfusion: {hold: 0.0, anchor: 0.05, n_components: 6}\n")
    cfg = load_model(LearnConfig, p)
    assert cfg.approximator == "lwr" and cfg.fusion.n_components == 6 and cfg.tail == 0.3


@pytest.mark.parametrize(("text", "field", "value"), [
    ("tail_weight: .nan", "tail_weight", None),
    ("tail: true", "tail", True),
    ("tail: -0.1", "tail", -0.1),
    ("approximator: gmr", "approximator", "gmr"),
    ("overlap: 1.0", "overlap", 1.0),
    ("n_basis: 1000000000", "n_basis", 1000000000),
    ("goal_response: instant", "goal_response", "instant"),
    ("fusion: {anchor: 0.9}", "fusion.anchor", 0.9),
    ("fusion: {hold: .inf}", "fusion.hold", None),
    ("fusion: {holds: 0.1}", "fusion.holds", 0.1),
])
def test_bad_fit_options_name_file_field_and_value(tmp_path: Path, text: str, field: str,
                                                   value: object) -> None:
    p = tmp_path / "learn.yaml"
    p.write_text(text + "\n")
    with pytest.raises(ConfigError) as info:
        load_model(LearnConfig, p)
    assert info.value.field == field and "learn.yaml" in str(info.value)
    if value is not None:
        assert info.value.value == value
