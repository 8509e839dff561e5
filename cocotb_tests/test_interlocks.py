"""pytest entry for the input conditioning + watchdog + interlocks cocotb tests.

The wrapper ``SafetyTop`` joins the three blocks exactly as the motion core will (pins →
:class:`hdl.inputs.InputConditioner` → :class:`hdl.interlocks.Interlocks`, with
:class:`hdl.watchdog.Watchdog` feeding ``watchdog_expired``) and exposes every port flat, so
the testbench (``cocotb_tests.interlocks_tb``) drives raw pins and reads the reactions.
The measured figures are written to ``figures.json`` in the build folder and printed.
"""

from __future__ import annotations

import json

from amaranth.hdl import Module
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from hdl.inputs import InputConditioner
from hdl.interlocks import Interlocks
from hdl.watchdog import Watchdog
from sim.runner import run_cocotb

N_AXES = 4
PIN_PORTS = ("estop_pin", "limit_min_pin", "limit_max_pin", "alarm_pin", "material_pin",
             "debounce", "limit_min_active_low", "limit_max_active_low", "alarm_active_low",
             "material_active_low")
INTERLOCK_INPUTS = ("ext_faults", "idle", "reaction", "stop_enable", "clear", "clear_stb",
                    "material_clear", "irq_enable", "enable_request")
INTERLOCK_OUTPUTS = ("kill", "stop_request", "inhibit_pos", "inhibit_neg", "enable_allowed",
                     "enable", "faults", "fault", "cause_valid", "cause_source", "cause_axis",
                     "cause_side", "material_event", "irq", "irq_pending", "input_levels")


class SafetyTop(wiring.Component):
    """Test wrapper: input conditioner, watchdog and interlocks, every port flat.

    Members
    -------
    <pin and polarity ports of InputConditioner> : In
        Forwarded unchanged (``estop_pin``, ``limit_min_pin``, ..., ``debounce``).
    wdt_period : In(32)
        Watchdog period [cycles], 0 = off.
    wdt_kick : In(1)
        Heartbeat strobe.
    wdt_expired, wdt_armed : Out(1)
        The watchdog's outputs.
    <interlock ports> : In / Out
        Every configuration, strobe and output port of ``Interlocks`` under its own name.
    """

    def __init__(self) -> None:
        cond = InputConditioner(N_AXES)
        lock = Interlocks(N_AXES)
        members = {name: In(len(getattr(cond, name))) for name in PIN_PORTS}
        members.update({name: In(len(getattr(lock, name))) for name in INTERLOCK_INPUTS})
        members.update({name: Out(len(getattr(lock, name))) for name in INTERLOCK_OUTPUTS})
        members.update({"wdt_period": In(32), "wdt_kick": In(1), "wdt_expired": Out(1),
                        "wdt_armed": Out(1)})
        self._cond, self._lock = cond, lock
        super().__init__(members)

    def elaborate(self, platform: object) -> Module:
        m = Module()
        m.submodules.cond = cond = self._cond
        m.submodules.lock = lock = self._lock
        m.submodules.wdt = wdt = Watchdog()
        wiring.connect(m, cond.conditioned, lock.inputs)
        m.d.comb += [getattr(cond, name).eq(getattr(self, name)) for name in PIN_PORTS]
        m.d.comb += [getattr(lock, name).eq(getattr(self, name)) for name in INTERLOCK_INPUTS]
        m.d.comb += [getattr(self, name).eq(getattr(lock, name)) for name in INTERLOCK_OUTPUTS]
        m.d.comb += [
            wdt.period.eq(self.wdt_period),
            wdt.kick.eq(self.wdt_kick),
            lock.watchdog_expired.eq(wdt.expired),
            self.wdt_expired.eq(wdt.expired),
            self.wdt_armed.eq(wdt.armed),
        ]
        return m


def test_interlocks_cocotb():
    build = run_cocotb("interlocks", SafetyTop(), "cocotb_tests.interlocks_tb")
    figures = json.loads((build / "figures.json").read_text())
    print(json.dumps(figures, indent=1))
    # The figures the testbench measured, checked here against the documented timing.
    for source, rows in figures["latency"].items():
        for row in rows:
            expected = 2 + max(row["debounce"], 1)
            assert row["min_edges"] == row["max_edges"] == expected, (source, row, expected)
    for row in figures["threshold"]:
        assert row["shortest_tripping_pulse"] == max(row["debounce"], 1), row
    for row in figures["watchdog"]:
        assert row["kick_to_kill_cycles"] == row["period"] + 1, row
