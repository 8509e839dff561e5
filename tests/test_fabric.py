"""``sim.fabric.FabricConfig``: the core parameters it hands to the gateware and the model,
``area_first`` included, and its JSON form (the co-simulation's spec file)."""

from __future__ import annotations

import dataclasses

import pytest

from hdl.top import MotionCore
from sim.fabric import COSIM, HARDWARE, FabricConfig
from sim.model.core import CoreModel


def test_area_first_reaches_the_core_and_the_model():
    ice = dataclasses.replace(HARDWARE, fifo_depth=64, area_first=1)
    assert ice.core_params() == {"clk_hz": 50_000_000, "tick_log2": 10, "fifo_depth": 64,
                                 "area_first": 1}
    model = CoreModel(**ice.core_params())
    assert model.area_first == 1 and model.dp.ramp_stride == model.dp.ramp_latency == 16
    core = MotionCore(**ice.core_params())
    # built for its parameters only, never elaborated: no "created but never used" warnings
    core._MustUse__silence = core._datapath._MustUse__silence = True
    assert core.area_first == 1
    assert CoreModel(**COSIM.core_params()).dp.ramp_stride == 1  # the default: timing-first


def test_a_tick_too_short_for_the_area_first_ramp_is_refused_through_the_config():
    short = dataclasses.replace(COSIM, area_first=1)  # tick_log2 5, 4 axes: needs 7
    with pytest.raises(ValueError, match=r"tick_log2 must be at least 7 for 4 axes .* not 5"):
        CoreModel(**short.core_params())


def test_json_round_trip_and_older_specs_without_area_first():
    for cfg in (HARDWARE, dataclasses.replace(COSIM, area_first=1)):
        assert FabricConfig(**cfg.to_json()) == cfg
    old = {k: v for k, v in COSIM.to_json().items() if k != "area_first"}
    assert FabricConfig(**old).area_first == 0
