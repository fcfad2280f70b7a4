"""examples/contact_laws.py builds the runs its README rows name (configurations only: each
run itself takes 20-40 s and is measured, not tested).
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

from arbitrary_time.scenarios import CONTACT_OBSERVER, scenario_config

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "contact_laws.py"


@pytest.fixture(scope="module")
def example():
    spec = importlib.util.spec_from_file_location("contact_laws", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclass looks itself up there
    spec.loader.exec_module(module)
    yield module
    del sys.modules[spec.name]


def test_default_variant_is_the_scenario(example):
    """Only the plane's law is written out (its default, Kelvin–Voigt)."""
    cfg, base = example.config("ur5", example.Variant()), scenario_config("press_slide_release",
                                                                          "ur5")
    assert dict(cfg.environment_params) == {**base.environment_params, "law": "kelvin_voigt"}
    assert cfg.replace(environment_params=base.environment_params) == base


def test_variants_change_only_what_they_name(example):
    v = example.Variant(law="hunt_crossley", extra=3.0, observer_time=0.1,
                        extensions=("implicit_gain_update",), paper_observer=True,
                        noise_dq=1e-5, rate_source="levant")
    cfg = example.config("panda", v)
    base = scenario_config("press_slide_release", "panda", paper_observer=True)
    assert dict(cfg.observer_params) == {"T_o1": 0.1, "T_o2": 0.1,
                                         "implicit_gain_update": True, "rate_source": "levant"}
    assert cfg.sensor["noise_dq"] == 1e-5 and cfg.duration == base.duration + 3.0
    assert cfg.environment_params["law"] == "hunt_crossley"
    assert cfg.reference_params["times"][:2] == base.reference_params["times"][:2]
    assert list(cfg.reference_params["times"][2:]) == [t + 3.0 for t in
                                                       base.reference_params["times"][2:]]
    designed = example.config("panda", example.Variant(observer_time=0.01))
    assert dict(designed.observer_params) == {**CONTACT_OBSERVER, "T_o1": 0.01, "T_o2": 0.01}
