"""cocotb tests of input conditioning + watchdog + interlocks (wrapper ``SafetyTop``).

Raw pins are driven as on the board (E-stop, limits and alarms active-low, material
active-high); reactions are read on ``kill`` / ``stop_request`` / ``inhibit_*`` / the fault
register. No callback per clock: the testbench waits on ``ClockCycles``, ``Timer`` and edges of
the signals it measures. Latencies are counted in rising clock edges from the pin change to the
output change (the output always changes right after an edge), and in ns.

Figures go to ``figures.json`` in the simulator's working folder (the build folder):
``latency`` (per source and debounce setting, min / max over pin phases and axes),
``threshold`` (shortest E-stop pulse that trips, per setting), ``watchdog`` (kick to kill vs
period).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import cocotb
from cocotb.clock import Clock
from cocotb.triggers import ClockCycles, FallingEdge, RisingEdge, Timer, ValueChange, with_timeout
from cocotb.utils import get_sim_time

CLK_NS = 20  # 50 MHz, the hardware clock
N_AXES = 4
ALL = (1 << N_AXES) - 1
ESTOP, LIMIT, ALARM, WATCHDOG, WIRING = range(5)
ALL_FAULTS = (1 << 9) - 1
# Pin groups: idle (inactive) raw level of the whole group.
IDLE = {"estop_pin": 1, "limit_min_pin": ALL, "limit_max_pin": ALL, "alarm_pin": ALL,
        "material_pin": 0}


def record_figures(key: str, value: Any) -> None:
    path = Path.cwd() / "figures.json"
    data = json.loads(path.read_text()) if path.exists() else {}
    data[key] = value
    path.write_text(json.dumps(data, indent=1))


class TB:
    """Clock, reset, pin shadow values and a monitor counting ``kill`` rising edges."""

    def __init__(self, dut: Any) -> None:
        self.dut = dut
        self.pins = dict(IDLE)
        self.kill_rises = 0
        cocotb.start_soon(Clock(dut.clk, CLK_NS, unit="ns").start())

    async def _count_kills(self) -> None:
        while True:
            await RisingEdge(self.dut.kill)
            self.kill_rises += 1

    async def reset(self, debounce: int = 0) -> None:
        d = self.dut
        for name, value in IDLE.items():
            getattr(d, name).value = value
        self.pins = dict(IDLE)
        d.debounce.value = debounce
        d.limit_min_active_low.value = ALL
        d.limit_max_active_low.value = ALL
        d.alarm_active_low.value = ALL
        d.material_active_low.value = 0
        d.ext_faults.value = 0
        d.idle.value = 1
        d.reaction.value = 0
        d.stop_enable.value = 0x0FF  # everything stops except timing_wait
        d.clear.value = 0
        d.clear_stb.value = 0
        d.material_clear.value = 0
        d.irq_enable.value = 0
        d.enable_request.value = ALL
        d.wdt_period.value = 0
        d.wdt_kick.value = 0
        d.rst.value = 1
        await ClockCycles(d.clk, 4)
        d.rst.value = 0
        await ClockCycles(d.clk, 4)
        cocotb.start_soon(self._count_kills())

    def drive(self, pin: str, bit: int, active: bool) -> None:
        """Set one pin bit to its active (or idle) raw level; all active levels are 0 except
        the material sensor's."""
        idle_bit = (IDLE[pin] >> bit) & 1
        level = idle_bit ^ int(active)
        self.pins[pin] = (self.pins[pin] & ~(1 << bit)) | (level << bit)
        getattr(self.dut, pin).value = self.pins[pin]

    async def pulse(self, pin: str, bit: int, cycles: int) -> None:
        """An active pulse exactly ``cycles`` clock samples long (driven on falling edges)."""
        await FallingEdge(self.dut.clk)
        self.drive(pin, bit, True)
        await ClockCycles(self.dut.clk, cycles, rising=False)
        self.drive(pin, bit, False)

    async def strobe(self, **values: int) -> None:
        """Drive the given ports for exactly one clock sample, e.g. clear + clear_stb."""
        await FallingEdge(self.dut.clk)
        for name, value in values.items():
            getattr(self.dut, name).value = value
        await FallingEdge(self.dut.clk)
        for name in values:
            getattr(self.dut, name).value = 0

    async def clear(self, mask: int = ALL_FAULTS) -> None:
        await self.strobe(clear=mask, clear_stb=1)

    async def settle_and_clear(self, debounce: int) -> None:
        """Release every pin, let the release pass the debouncer, clear all, check clean."""
        for name, value in IDLE.items():
            getattr(self.dut, name).value = value
        self.pins = dict(IDLE)
        await ClockCycles(self.dut.clk, 2 + max(debounce, 1) + 3)
        await self.clear()
        await self.strobe(material_clear=1)
        await ClockCycles(self.dut.clk, 2)
        faults = int(self.dut.faults.value)
        assert faults == 0 and int(self.dut.kill.value) == 0, f"not clean: faults {faults:#x}"

    async def latency(self, pin: str, bit: int, output: str, out_bit: int, phase_ns: int,
                      debounce: int) -> tuple[int, float]:
        """(rising edges, ns) from a pin going active ``phase_ns`` after an edge to the output."""
        d = self.dut
        await RisingEdge(d.clk)
        t_edge = get_sim_time("ns")
        await Timer(phase_ns, unit="ns")
        t_pin = get_sim_time("ns")
        self.drive(pin, bit, True)
        signal = getattr(d, output)

        async def wait_bit() -> None:
            while not (int(signal.value) >> out_bit) & 1:
                await ValueChange(signal)

        await with_timeout(wait_bit(), (debounce + 10) * CLK_NS, "ns")
        t_out = get_sim_time("ns")
        edges = round((t_out - t_edge) / CLK_NS)
        assert abs(t_out - t_edge - edges * CLK_NS) < 1e-6, f"{output} changed off an edge"
        return edges, t_out - t_pin


SOURCES = [("estop", "estop_pin", 0, "kill", 0)]
SOURCES += [("limit_min", "limit_min_pin", a, "inhibit_neg", a) for a in range(N_AXES)]
SOURCES += [("limit_max", "limit_max_pin", a, "inhibit_pos", a) for a in range(N_AXES)]
SOURCES += [("alarm", "alarm_pin", a, "kill", 0) for a in range(N_AXES)]


@cocotb.test()
async def reaction_latency_sweep(dut: Any) -> None:
    """Pin → kill / inhibit, every source, several debounce settings and pin phases."""
    tb = TB(dut)
    results: dict[str, list[dict[str, Any]]] = {}
    for debounce in (0, 1, 4, 16):
        await tb.reset(debounce)
        for name, pin, bit, output, out_bit in SOURCES:
            seen = []
            for phase in (1, 7, 13, 19):
                seen.append(await tb.latency(pin, bit, output, out_bit, phase, debounce))
                await tb.settle_and_clear(debounce)
            row = {"debounce": debounce, "min_edges": min(e for e, _ in seen),
                   "max_edges": max(e for e, _ in seen), "min_ns": min(t for _, t in seen),
                   "max_ns": max(t for _, t in seen)}
            expected = 2 + max(debounce, 1)
            assert row["min_edges"] == row["max_edges"] == expected, (
                f"{name}[{bit}] debounce {debounce}: {row}, expected {expected} edges")
            rows = results.setdefault(name, [])
            if rows and rows[-1]["debounce"] == debounce:  # merge the axes of one setting
                last = rows[-1]
                for key, pick in (("min_edges", min), ("max_edges", max), ("min_ns", min),
                                  ("max_ns", max)):
                    last[key] = pick(last[key], row[key])
            else:
                rows.append(row)
    record_figures("latency", results)


GLITCH_TARGETS = [("estop_pin", 0), ("material_pin", 0)]
GLITCH_TARGETS += [(p, a) for p in ("limit_min_pin", "limit_max_pin", "alarm_pin")
                   for a in range(N_AXES)]


def tripped(dut: Any, pin: str, bit: int) -> bool:
    faults = int(dut.faults.value)
    if pin == "estop_pin":
        return bool(faults >> ESTOP & 1)
    if pin == "material_pin":
        return bool(int(dut.material_event.value))
    if pin == "alarm_pin":
        return bool(faults >> ALARM & 1) and int(dut.cause_axis.value) == bit
    inhibit = dut.inhibit_neg if pin == "limit_min_pin" else dut.inhibit_pos
    return bool(faults >> LIMIT & 1) and bool(int(inhibit.value) >> bit & 1)


@cocotb.test()
async def glitch_sweep_every_input(dut: Any) -> None:
    """Pulses of debounce-1 cycles never trip any input; debounce and debounce+1 always do."""
    tb = TB(dut)
    for debounce in (3, 8):
        await tb.reset(debounce)
        for pin, bit in GLITCH_TARGETS:
            for length in (1, debounce - 1, debounce, debounce + 1):
                kills_before = tb.kill_rises
                await tb.pulse(pin, bit, length)
                await ClockCycles(dut.clk, 2 + debounce + 4)
                hit = tripped(dut, pin, bit)
                should = length >= debounce
                assert hit == should, (
                    f"{pin}[{bit}] pulse {length} cycles, debounce {debounce}: tripped={hit}")
                if not should and pin != "material_pin":
                    assert tb.kill_rises == kills_before, f"{pin}[{bit}]: short pulse hit kill"
                await tb.settle_and_clear(debounce)


@cocotb.test()
async def debounce_threshold(dut: Any) -> None:
    """Shortest E-stop pulse that trips, per debounce setting (the figure)."""
    tb = TB(dut)
    rows = []
    for debounce in (0, 1, 2, 5, 16, 100, 1000):
        await tb.reset(debounce)
        effective = max(debounce, 1)
        shortest = None
        for length in range(max(effective - 2, 1), effective + 2):
            await tb.pulse("estop_pin", 0, length)
            await ClockCycles(dut.clk, 2 + effective + 4)
            hit = bool(int(dut.faults.value) >> ESTOP & 1)
            await tb.settle_and_clear(debounce)
            if hit and shortest is None:
                shortest = length
            assert hit == (length >= effective), f"debounce {debounce}: {length} -> {hit}"
        rows.append({"debounce": debounce, "shortest_tripping_pulse": shortest})
    record_figures("threshold", rows)


@cocotb.test()
async def watchdog_expiry_vs_period(dut: Any) -> None:
    """Kicks every P cycles keep it quiet; after the last kick, kill exactly P + 1 cycles later."""
    tb = TB(dut)
    await tb.reset(0)
    rows = []
    for period in (1, 2, 10, 100, 1000, 50_000):
        dut.wdt_period.value = period
        kills = tb.kill_rises
        await FallingEdge(dut.clk)
        for _ in range(4 if period < 1000 else 2):  # kick cycles exactly `period` apart
            dut.wdt_kick.value = 1
            await FallingEdge(dut.clk)
            if period > 1:
                dut.wdt_kick.value = 0
                # period - 1 cycles with no per-clock callback; the Timer ends mid-cycle so the
                # FallingEdge after it cannot race the clock in the same time step.
                await Timer((period - 2) * CLK_NS + CLK_NS // 4, unit="ns")
                await FallingEdge(dut.clk)
        assert tb.kill_rises == kills and int(dut.faults.value) == 0, (
            f"period {period}: expired although kicked in time")
        dut.wdt_kick.value = 1  # the last kick, `period` after the previous one
        t_kick = get_sim_time("ns") - CLK_NS / 2  # start of the kick cycle
        await FallingEdge(dut.clk)
        dut.wdt_kick.value = 0
        await with_timeout(RisingEdge(dut.kill), (period + 10) * CLK_NS, "ns")
        cycles = round((get_sim_time("ns") - t_kick) / CLK_NS)
        assert cycles == period + 1, f"period {period}: kill {cycles} cycles after the kick"
        await ClockCycles(dut.clk, 2)
        assert int(dut.faults.value) == 1 << WATCHDOG, f"faults {int(dut.faults.value):#x}"
        assert int(dut.cause_source.value) == WATCHDOG
        # Recovery: a clear alone is refused while expired; kick, then clear.
        await tb.clear(1 << WATCHDOG)
        await ClockCycles(dut.clk, 2)
        assert int(dut.kill.value) == 1, "watchdog fault cleared while still expired"
        dut.wdt_period.value = 0  # disarm so the next kick/clear cannot race a new expiry
        await tb.strobe(wdt_kick=1)
        await tb.clear(1 << WATCHDOG)
        await ClockCycles(dut.clk, 2)
        assert int(dut.kill.value) == 0 and int(dut.faults.value) == 0
        rows.append({"period": period, "kick_to_kill_cycles": cycles,
                     "period_us_at_50MHz": period * CLK_NS / 1000})
    record_figures("watchdog", rows)


@cocotb.test()
async def watchdog_controlled_stop_drops_enables_when_idle(dut: Any) -> None:
    tb = TB(dut)
    await tb.reset(0)
    dut.reaction.value = 1 << WATCHDOG
    dut.idle.value = 0
    dut.wdt_period.value = 20
    await tb.strobe(wdt_kick=1)
    await with_timeout(RisingEdge(dut.stop_request), 40 * CLK_NS, "ns")
    assert int(dut.kill.value) == 0 and int(dut.enable.value) == ALL, "enables dropped early"
    await ClockCycles(dut.clk, 5)
    dut.idle.value = 1  # the datapath finished its deceleration
    await ClockCycles(dut.clk, 1)
    assert int(dut.enable.value) == 0, "enables kept after the controlled stop completed"


@cocotb.test()
async def both_limits_is_a_wiring_fault(dut: Any) -> None:
    tb = TB(dut)
    await tb.reset(4)
    await FallingEdge(dut.clk)
    tb.drive("limit_min_pin", 2, True)
    tb.drive("limit_max_pin", 2, True)
    await ClockCycles(dut.clk, 2 + 4 + 3)
    faults = int(dut.faults.value)
    assert faults >> WIRING & 1, f"no wiring fault: {faults:#x}"
    cause = (int(dut.cause_source.value), int(dut.cause_axis.value))
    assert cause == (WIRING, 2), f"cause {cause}"
    assert int(dut.inhibit_pos.value) == int(dut.inhibit_neg.value) == 0b0100
    await tb.clear()
    await ClockCycles(dut.clk, 3)
    assert int(dut.faults.value) >> WIRING & 1, "wiring fault cleared while both still active"
    await tb.settle_and_clear(4)


@cocotb.test()
async def sticky_w1c_cause_and_clear_never_restarts(dut: Any) -> None:
    tb = TB(dut)
    await tb.reset(2)
    dut.irq_enable.value = (1 << ALARM) | (1 << 9)
    await tb.pulse("alarm_pin", 1, 5)  # a short (but accepted) alarm on axis 1
    await ClockCycles(dut.clk, 10)
    await FallingEdge(dut.clk)
    tb.drive("estop_pin", 0, True)  # E-stop pressed and held
    await ClockCycles(dut.clk, 10)
    faults = int(dut.faults.value)
    assert faults == (1 << ALARM) | (1 << ESTOP), f"faults {faults:#x}"
    cause = (int(dut.cause_source.value), int(dut.cause_axis.value))
    assert cause == (ALARM, 1), f"first cause overwritten: {cause}"
    assert int(dut.irq.value) == 1 and int(dut.kill.value) == 1
    await tb.clear(1 << ESTOP)  # refused: E-stop still pressed
    await ClockCycles(dut.clk, 3)
    assert int(dut.faults.value) >> ESTOP & 1 and int(dut.kill.value) == 1
    await FallingEdge(dut.clk)
    tb.drive("estop_pin", 0, False)  # released, but still latched
    await ClockCycles(dut.clk, 10)
    assert int(dut.kill.value) == 1, "E-stop unlatched by its release alone"
    await tb.clear(1 << ESTOP)  # W1C of estop only
    await ClockCycles(dut.clk, 2)
    assert int(dut.faults.value) == 1 << ALARM, f"faults {int(dut.faults.value):#x}"
    await tb.clear(1 << ALARM)
    await ClockCycles(dut.clk, 2)
    assert int(dut.faults.value) == 0 and int(dut.cause_valid.value) == 0
    # Clearing never restarts anything: kill / stop_request stay low, no IRQ, no new kill edge.
    kills = tb.kill_rises
    await ClockCycles(dut.clk, 50)
    assert tb.kill_rises == kills and int(dut.stop_request.value) == 0
    assert int(dut.irq.value) == 0 and int(dut.enable.value) == ALL
    # Material sensor: sticky event, IRQ, W1C.
    await tb.pulse("material_pin", 0, 4)
    await ClockCycles(dut.clk, 8)
    assert int(dut.material_event.value) == 1 and int(dut.irq.value) == 1
    await tb.strobe(material_clear=1)
    await ClockCycles(dut.clk, 1)
    assert int(dut.material_event.value) == 0 and int(dut.irq.value) == 0
