"""The one settings mechanism: frozen Settings dataclasses, one validator, one flat conversion."""

from __future__ import annotations

import dataclasses

import pytest

from forceinv import control
from forceinv.control.settings import (
    Settings,
    SettingsTypeError,
    number,
    option_name,
    settings_from_options,
)
from forceinv.errors import OptionError


@dataclasses.dataclass(frozen=True)
class _Gains(Settings):
    gain: float = number(1.0, option="k_gain")
    share: float = number(0.5, below=1.0)
    low: float = number(0.0)
    high: float = number(1.0)

    def check(self) -> None:
        if self.high < self.low:
            raise OptionError(f"invalid high={self.high!r}: must be >= low={self.low!r}")


def test_alias_names_the_flat_option_everywhere():
    assert _Gains.option_names() == ("k_gain", "share", "low", "high")
    assert _Gains.option_fields()["k_gain"] == "gain"
    with pytest.raises(OptionError, match=r"invalid k_gain=-1\.0: must be finite and >= 0\.0"):
        _Gains(gain=-1.0)
    assert _Gains().with_options(k_gain=2) == _Gains(gain=2.0)
    assert isinstance(_Gains(gain=2).gain, float)  # normalised by the validator


def test_below_is_an_open_upper_bound():
    assert _Gains(share=0.0).share == 0.0
    with pytest.raises(OptionError, match=r"invalid share=1\.0: must lie in \[0\.0, 1\.0\)"):
        _Gains(share=1.0)


def test_cross_field_rules_run_on_construction_and_on_every_copy():
    with pytest.raises(OptionError, match="high"):
        _Gains(low=2.0)
    with pytest.raises(OptionError, match="high"):
        _Gains().replace(low=2.0)
    with pytest.raises(OptionError, match="high"):
        _Gains().with_options(low=2.0)
    with pytest.raises(OptionError, match="alpha"):
        control.CurvatureFeedbackSettings(alpha=1.0)
    with pytest.raises(OptionError, match="lookahead_max"):
        control.MAPSettings(lookahead_min=2.0, lookahead_max=1.0)
    with pytest.raises(OptionError, match="alpha"):
        control.make("curvature_feedback_inverse", alpha=1.0)


def test_settings_from_options_maps_aliases_and_names_unknown_options():
    defaults = {"gains": _Gains()}
    chosen = settings_from_options(defaults, {"k_gain": 3.0, "share": 0.25}, "demo")
    assert chosen["gains"] == _Gains(gain=3.0, share=0.25)
    on_top = settings_from_options(defaults, {"gains": _Gains(low=0.5), "k_gain": 3.0}, "demo")
    assert on_top["gains"] == _Gains(gain=3.0, low=0.5)
    with pytest.raises(OptionError, match="unknown option 'gain' for controller 'demo'"):
        settings_from_options(defaults, {"gain": 3.0}, "demo")  # the field name is not an option
    with pytest.raises(SettingsTypeError, match="must be a _Gains") as raised:
        settings_from_options(defaults, {"gains": 1.0}, "demo")
    assert isinstance(raised.value, OptionError) and isinstance(raised.value, TypeError)


@pytest.mark.parametrize("name", ["mpc", "mppi"])
def test_receding_horizon_controllers_use_the_one_mechanism(name):
    cls = control.controller_class(name)
    assert set(cls.settings_groups) == {"weights", "settings"}
    assert not hasattr(cls, "flat_option_names")
    assert all(isinstance(group, Settings) for group in cls.settings_groups.values())
    with pytest.raises(OptionError, match="unknown option 'horizn'"):
        cls(horizn=5)  # the constructor itself, not only make's pre-check
    with pytest.raises(OptionError, match="unknown option 'cte'"):
        cls(cte=5.0)  # Weights.cte is the flat option q_cte
    assert cls(terminal_weight=2.0).weights == control.Weights(terminal=2.0)


@pytest.mark.parametrize("name", control.names())
def test_every_field_is_validated_and_every_flat_option_has_one_group(name):
    groups = getattr(control.controller_class(name), "settings_groups", None) or {}
    owners: dict[str, str] = {}
    for key, default in groups.items():
        for item in dataclasses.fields(default):
            assert "check" in item.metadata, f"{type(default).__name__}.{item.name}"
            option = option_name(item)
            assert option not in owners, f"{option} in {owners.get(option)} and {key}"
            owners[option] = key
