"""Bit-exact, event-driven model of ``hdl.interlocks`` (the fault logic of the motion core).

Pure integers. Cycle and change-list conventions as in :mod:`sim.model.inputs`: level inputs
are given as "value from cycle c on", strobes as "high in cycle c"; every output's history is a
change list (value from that cycle on). The model evaluates one cycle only where something can
change (at input events and until the state settles, at most two cycles later) and skips the
quiet stretches, so a long run costs per event, not per clock.

Typical composition (the full-core model)::

    il = InterlocksModel(n_axes=4)
    for c, v in InputsModel(4, debounce=50).condition("estop", 0, pin_changes):
        il.set(c, estop=v)
    for c, v in predict_watchdog(kicks, period).expired:
        il.set(c, watchdog_expired=v)
    il.clear(2000, mask=0b1)
    il.run_until(5000)
    il.history["kill"]                      # [(0, 0), (c_kill, 1), (2001, 0)]

The semantics are those of the ``hdl/interlocks.py`` docstring; this file restates them as
integer operations on bit masks.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass, replace

__all__ = ["InterlocksModel", "InterlocksState"]

N_BASE = 5  # estop, limit, alarm, watchdog, wiring; spare bits follow
# Fault bit indices in cause-capture priority order (spare bits follow in index order).
PRIORITY = (0, 4, 2, 1, 3)


@dataclass(frozen=True)
class InterlocksState:
    """Every register of the block (bit masks over axes where per axis)."""

    estop: int = 0
    watchdog: int = 0
    spare: int = 0
    trip_min: int = 0
    trip_max: int = 0
    alarm: int = 0
    wiring: int = 0
    limit_halt: int = 0
    stopped: int = 0
    material_prev: int = 0
    material_event: int = 0
    cause_valid: int = 0
    cause_source: int = 0
    cause_axis: int = 0
    cause_side: int = 0


def _lowest(mask: int) -> int:
    return (mask & -mask).bit_length() - 1


class InterlocksModel:
    """Cycle-exact model of :class:`hdl.interlocks.Interlocks`, driven by events.

    Parameters
    ----------
    n_axes, n_ext : as the RTL's constructor.

    Level inputs (``set``): ``estop``, ``limit_min``, ``limit_max``, ``alarm``, ``material``
    (conditioned levels, per-axis ones as masks), ``watchdog_expired``, ``ext_faults``, ``idle``,
    ``reaction``, ``stop_enable``, ``irq_enable``, ``enable_request``; each starts at the port's
    reset value. Strobes: :meth:`clear` (``clear`` mask with ``clear_stb``) and
    :meth:`clear_material`.
    """

    OUTPUTS = (
        "kill", "stop_request", "inhibit_pos", "inhibit_neg", "enable_allowed", "enable",
        "faults", "fault", "cause_valid", "cause_source", "cause_axis", "cause_side",
        "material_event", "irq", "irq_pending", "input_levels",
    )

    def __init__(self, n_axes: int = 4, n_ext: int = 4) -> None:
        if not isinstance(n_axes, int) or not 1 <= n_axes <= 16:
            raise ValueError(f"Axis count must be an integer in 1..16, not {n_axes!r}")
        if not isinstance(n_ext, int) or not 0 <= n_ext <= 11:
            raise ValueError(f"Spare fault count must be an integer in 0..11, not {n_ext!r}")
        self.n_axes = n_axes
        self.n_ext = n_ext
        self.n_faults = N_BASE + n_ext
        stop_init = (1 << self.n_faults) - 1
        if n_ext >= 4:  # timing_wait (spare bit 3) is a warning by default
            stop_init &= ~(1 << (N_BASE + 3))
        self.levels: dict[str, int] = {
            "estop": 0, "limit_min": 0, "limit_max": 0, "alarm": 0, "material": 0,
            "watchdog_expired": 0, "ext_faults": 0, "idle": 0, "reaction": 0,
            "stop_enable": stop_init, "irq_enable": 0, "enable_request": 0,
        }
        self.state = InterlocksState()
        self.cycle = 0  # next cycle to evaluate
        self._level_events: dict[int, dict[str, int]] = {}
        self._strobes: dict[int, dict[str, int]] = {}
        self._event_heap: list[int] = []  # cycles with a level change or strobe (may repeat)
        self.history: dict[str, list[tuple[int, int]]] = {name: [] for name in self.OUTPUTS}

    # -- feeding events -----------------------------------------------------------------------
    def _check_cycle(self, cycle: int) -> None:
        if not isinstance(cycle, int) or cycle < self.cycle:
            raise ValueError(
                f"Event cycle must be an integer >= {self.cycle} (already simulated), "
                f"not {cycle!r}"
            )

    def set(self, cycle: int, **levels: int) -> None:
        """Level inputs take these values from ``cycle`` on."""
        self._check_cycle(cycle)
        for name, value in levels.items():
            if name not in self.levels:
                raise ValueError(f"Level input must be one of {sorted(self.levels)}, not {name!r}")
            if not isinstance(value, int) or value < 0:
                raise ValueError(f"{name} must be a non-negative integer mask, not {value!r}")
        self._level_events.setdefault(cycle, {}).update(levels)
        heapq.heappush(self._event_heap, cycle)

    def clear(self, cycle: int, mask: int) -> None:
        """W1C write of the fault register in ``cycle`` (``clear`` = mask, ``clear_stb`` high)."""
        self._check_cycle(cycle)
        self._strobes.setdefault(cycle, {})["clear"] = mask
        heapq.heappush(self._event_heap, cycle)

    def clear_material(self, cycle: int) -> None:
        """``material_clear`` strobe in ``cycle``."""
        self._check_cycle(cycle)
        self._strobes.setdefault(cycle, {})["material_clear"] = 1
        heapq.heappush(self._event_heap, cycle)

    # -- evaluation ---------------------------------------------------------------------------
    def outputs(self, state: InterlocksState | None = None) -> dict[str, int]:
        """Outputs in the current cycle (they never depend on the strobes)."""
        s = self.state if state is None else state
        v = self.levels
        n_mask = (1 << self.n_axes) - 1
        spare_mask = (1 << self.n_ext) - 1
        faults = self._pack(s.estop, s.trip_min | s.trip_max, s.alarm, s.watchdog, s.wiring,
                            s.spare)
        new_trip = (v["limit_min"] & ~s.trip_min) | (v["limit_max"] & ~s.trip_max)
        wiring_in = v["limit_min"] & v["limit_max"]
        wants = self._pack(
            v["estop"] | s.estop,
            1 if (new_trip & n_mask) or s.limit_halt else 0,
            v["alarm"] | s.alarm,
            v["watchdog_expired"] | s.watchdog,
            wiring_in | s.wiring,
            (v["ext_faults"] | s.spare) & spare_mask,
        )
        wants &= v["stop_enable"] | 1
        reaction = v["reaction"]
        kill = int(bool(wants & 1) or bool(wants & ~reaction & ~1))
        stop_request = int(bool(wants & reaction & ~1))
        allowed = int(not kill and not (stop_request and (s.stopped or v["idle"])))
        pending = (faults | (s.material_event << self.n_faults)) & v["irq_enable"]
        n = self.n_axes
        return {
            "kill": kill,
            "stop_request": stop_request,
            "inhibit_pos": (v["limit_max"] | s.trip_max) & n_mask,
            "inhibit_neg": (v["limit_min"] | s.trip_min) & n_mask,
            "enable_allowed": allowed,
            "enable": v["enable_request"] & n_mask if allowed else 0,
            "faults": faults,
            "fault": int(faults != 0),
            "cause_valid": s.cause_valid,
            "cause_source": s.cause_source,
            "cause_axis": s.cause_axis,
            "cause_side": s.cause_side,
            "material_event": s.material_event,
            "irq": int(pending != 0),
            "irq_pending": pending,
            "input_levels": (v["estop"] & 1) | (v["limit_min"] & n_mask) << 1
            | (v["limit_max"] & n_mask) << (1 + n) | (v["alarm"] & n_mask) << (1 + 2 * n)
            | (v["material"] & 1) << (1 + 3 * n),
        }

    def _pack(self, estop: int, limit: int, alarm: int, watchdog: int, wiring: int,
              spare: int) -> int:
        bits = [estop, limit, alarm, watchdog, wiring]
        packed = sum(int(bool(b)) << i for i, b in enumerate(bits))
        return packed | ((spare & ((1 << self.n_ext) - 1)) << N_BASE)

    def _next(self, strobes: dict[str, int], out: dict[str, int]) -> InterlocksState:
        s, v = self.state, self.levels
        n_mask = (1 << self.n_axes) - 1
        spare_mask = (1 << self.n_ext) - 1
        wipe = strobes.get("clear", 0) & ((1 << self.n_faults) - 1) if "clear" in strobes else 0

        def bit(i: int) -> bool:
            return bool(wipe >> i & 1)

        estop = (v["estop"] & 1) | (0 if bit(0) else s.estop)
        trip_min = (v["limit_min"] | (0 if bit(1) else s.trip_min)) & n_mask
        trip_max = (v["limit_max"] | (0 if bit(1) else s.trip_max)) & n_mask
        alarm = (v["alarm"] | (0 if bit(2) else s.alarm)) & n_mask
        watchdog = (v["watchdog_expired"] & 1) | (0 if bit(3) else s.watchdog)
        wiring = ((v["limit_min"] & v["limit_max"]) | (0 if bit(4) else s.wiring)) & n_mask
        spare = (v["ext_faults"] | (s.spare & ~(wipe >> N_BASE))) & spare_mask
        new_trip = ((v["limit_min"] & ~s.trip_min) | (v["limit_max"] & ~s.trip_max)) & n_mask
        limit_halt = int(bool(new_trip) or (bool(s.limit_halt) and not bit(1)))
        stopped = int(bool(out["stop_request"]) and bool(s.stopped or v["idle"]))
        material = v["material"] & 1
        material_event = int(
            bool(material and not s.material_prev)
            or (bool(s.material_event) and not strobes.get("material_clear", 0))
        )
        nxt = replace(
            s, estop=estop, watchdog=watchdog, spare=spare, trip_min=trip_min,
            trip_max=trip_max, alarm=alarm, wiring=wiring, limit_halt=limit_halt,
            stopped=stopped, material_prev=material, material_event=material_event,
        )
        if not s.cause_valid or bit(s.cause_source):
            nxt = replace(nxt, **self._capture(nxt))
        return nxt

    def _capture(self, n: InterlocksState) -> dict[str, int]:
        """Cause record from the next-state latches, by priority (or none)."""
        per_source = {
            0: n.estop, 1: n.trip_min | n.trip_max, 2: n.alarm, 3: n.watchdog, 4: n.wiring,
        }
        for i in range(self.n_ext):
            per_source[N_BASE + i] = n.spare >> i & 1
        for source in (*PRIORITY, *range(N_BASE, self.n_faults)):
            mask = per_source[source]
            if not mask:
                continue
            axis = side = 0
            if source in (2, 4):
                axis = _lowest(mask)
            elif source == 1:
                axis = _lowest(mask)
                side = 0 if n.trip_min >> axis & 1 else 1
            return {"cause_valid": 1, "cause_source": source, "cause_axis": axis,
                    "cause_side": side}
        return {"cause_valid": 0, "cause_source": 0, "cause_axis": 0, "cause_side": 0}

    def _record(self, cycle: int, out: dict[str, int]) -> None:
        for name, value in out.items():
            changes = self.history[name]
            if not changes or changes[-1][1] != value:
                changes.append((cycle, value))

    def run_until(self, end: int) -> None:
        """Evaluate every cycle before ``end``; afterwards ``self.cycle == end``."""
        while self.cycle < end:
            c = self.cycle
            self.levels.update(self._level_events.pop(c, {}))
            strobes = self._strobes.pop(c, {})
            out = self.outputs()
            self._record(c, out)
            nxt = self._next(strobes, out)
            settled = nxt == self.state
            self.state = nxt
            self.cycle = c + 1
            heap = self._event_heap
            while heap and heap[0] <= c:
                heapq.heappop(heap)
            if settled:
                # Nothing changes until the next event: jump there (outputs stay recorded).
                self.cycle = min(end, heap[0]) if heap else end

    def value(self, name: str, cycle: int) -> int:
        """An output's value in ``cycle`` (which must have been evaluated)."""
        if cycle >= self.cycle:
            raise ValueError(f"Cycle must be < {self.cycle} (evaluated so far), not {cycle!r}")
        current = 0
        for start, value in self.history[name]:
            if start > cycle:
                break
            current = value
        return current
