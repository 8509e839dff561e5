"""The register side of the full-core model: what a bank write does to the block models and
what the fabric drives into the bank's read-only fields, exactly as ``hdl/top.py`` wires them.

A mixin of :class:`sim.model.core.CoreModel` (it uses the core's block models and state);
split off so the event loop and the wiring each read as one concept. Pure integers.
"""

from __future__ import annotations

from sw.regmap import Access

from .datapath import State
from .inputs import Changes, value_at

__all__ = ["PARAM_REGS", "TIMING_PARAMS", "RegisterSide", "record"]

PARAM_REGS = {"STEP_LEN": "step_len", "STEP_SPACE": "step_space", "DIR_SETUP": "dir_setup",
              "DIR_HOLD": "dir_hold", "JOG_VEL": "jog_vel", "JOG_ACCEL": "jog_accel",
              "JOG_JERK": "jog_jerk", "STOP_DECEL": "stop_decel", "VMAX": "vmax"}
"""Per-axis registers (name after ``AXISn_``) and the datapath port each drives."""
TIMING_PARAMS = ("step_len", "step_space", "dir_setup", "dir_hold")
_MASK64 = (1 << 64) - 1


def record(changes: Changes, c: int, v: int) -> None:
    """Append ``(c, v)`` to a change list if the level changes (same cycle: replace)."""
    if changes[-1][1] != v:
        if changes[-1][0] == c:
            changes[-1] = (c, v)
        else:
            changes.append((c, v))


class RegisterSide:
    """Write effects and read-out of :class:`sim.model.core.CoreModel` (see module doc)."""

    def _strobe(self, e: int, name: str, word: int) -> None:
        dp = self.dp
        if name == "SEG_DATA":
            dp.push_word(e, word)
        elif name == "CTRL":
            for bit, s in enumerate(("start", "stop", "abort")):
                if word >> bit & 1:  # abort passes one more register (registered_inputs)
                    dp.strobe(e + 1 if s == "abort" else e, s)
        elif name == "WDT_KICK":
            self._wdt.event(e, kick=True)
        else:
            axis = self.regmap.by_name(name).axis
            if word & 1:
                dp.strobe(e, "jog_start", 1 << axis)
            if word >> 1 & 1:
                dp.strobe(e, "jog_stop", 1 << axis)

    def _clear(self, e: int, name: str, bits: int) -> None:
        if name == "MATERIAL_EVENT":
            if bits & 1:
                self.ilk.clear_material(e)
            return
        self._clr[e] = bits
        self.ilk.clear(e, bits)
        dp_mask = sum(1 << i for i, sb in enumerate(self._spare_bit) if bits >> sb & 1)
        if dp_mask:
            self.dp.strobe(e, "clear_flags", dp_mask)

    def _rw_changed(self, e: int, name: str) -> None:
        """An RW register's value changed from cycle ``e`` on: tell the blocks that sample it
        (those read at every head, such as ENABLE or FAULT_REACTION, need nothing)."""
        b = self.bank
        reg = self.regmap.by_name(name)
        if reg.axis is not None:
            short = name.split("_", 1)[1]
            param = PARAM_REGS.get(short)
            if param is not None:
                field = reg.fields[0].name
                v = b.field(name, field)
                self.dp.set_param(e, param, v, reg.axis)
                if param in TIMING_PARAMS:
                    self._zero_timing(e, (param, reg.axis), v == 0)
            return
        if name == "WDT_PERIOD":
            self._wdt.event(e, period=b.field(name, "cycles"))
        elif name == "DEBOUNCE":
            self._debounce.append((e, b.field(name, "cycles")))
            for g in self._cond:
                self._recondition(g)
        elif name == "INPUT_POLARITY":
            word = b.value(name)
            for g in self._polarity:
                f = reg.field(g)
                if f.decode(word) != f.decode(self._pol_word):
                    self._polarity[g].append((e, f.decode(word)))
                    self._recondition(g)
            self._pol_word = word
        elif name == "OUTPUTS":
            record(self.gripper_changes, e, b.field(name, "gripper"))

    def _zero_timing(self, e: int, key: tuple[str, int], zero: bool) -> None:
        before = bool(self._zero_params)
        if zero:
            self._zero_params.add(key)
        else:
            self._zero_params.discard(key)
        after = bool(self._zero_params)
        if after and not before:
            self._zero_spans.append([e, None])
        elif before and not after:
            self._zero_spans[-1][1] = e

    # --- what the fabric drives into the bank ----------------------------------------------

    def _drive(self, name: str, c: int) -> None:
        """Drive the ``R`` fields of register ``name`` (both halves of a pair) at cycle ``c``."""
        b, dp, ilk = self.bank, self.dp, self.ilk
        reg = self.regmap.by_name(name)
        h = {k: ilk.history[k][-1][1] for k in ilk.OUTPUTS}
        if reg.wide is not None:
            wide = self.regmap.wide[reg.wide]
            if wide.access is not Access.R:
                return
            if reg.wide == "TICKS":
                v = c // self.T
            elif reg.wide.endswith("_VEL"):
                v = dp.tracks[reg.axis].vel_at(c)
            else:  # RUN_TICK
                v = value_at(self._run_tick, c, 0)
            v &= _MASK64
            b.drive(wide.lo.name, v & 0xFFFF_FFFF)
            b.drive(wide.hi.name, v >> 32)
            return
        n_mask = (1 << self.axes) - 1
        if reg.axis is not None:
            a = reg.axis
            short = name.split("_", 1)[1]
            if short == "POS":
                b.drive(name, dp.sgs[a].pos & 0xFFFF_FFFF)
            elif short == "AXIS_STATUS":
                b.drive_fields(
                    name, moving=int(dp.tracks[a].vel_at(c) != 0), dir=dp.sgs[a].dir,
                    limit_min=self._cond_at("limit_min", c) >> a & 1,
                    limit_max=self._cond_at("limit_max", c) >> a & 1,
                    alarm=self._cond_at("alarm", c) >> a & 1,
                    inhibit_pos=h["inhibit_pos"] >> a & 1, inhibit_neg=h["inhibit_neg"] >> a & 1,
                    enabled=h["enable"] >> a & 1)
            return
        if name == "STATUS":
            st = dp.state
            running = st in (State.ARMED, State.RUN)
            level = dp.fifo_level()
            b.drive_fields(
                name, state=int(running or st == State.STOP) | int(st in (State.JOG,
                                                                          State.STOP)) << 1,
                fifo_empty=int(level == 0), fifo_full=int(level >= self.fifo_depth),
                fault=h["fault"], estop_in=self._cond_at("estop", c),
                enabled=int(h["enable"] != 0), jogging=int(st == State.JOG))
        elif name == "FAULT":
            b.drive(name, h["faults"])
        elif name == "FAULT_CAUSE":
            b.drive_fields(name, source=h["cause_source"] + 1 if h["cause_valid"] else 0,
                           axis=h["cause_axis"], side=h["cause_side"])
        elif name == "IRQ_STATUS":
            fifo_low = int(dp.fifo_level() < b.field("FIFO_LOW_WATER", "records"))
            word = h["irq_pending"] & ((1 << (len(self._irq_names) - 1)) - 1)
            word |= (fifo_low & b.field("IRQ_ENABLE", "fifo_low")) << (len(self._irq_names) - 1)
            b.drive(name, word)
        elif name == "FIFO_LEVEL":
            b.drive_fields(name, records=dp.fifo_level())
        elif name == "SEG_DONE":
            b.drive_fields(name, records=dp.records_done & 0xFFFF_FFFF)
        elif name == "INPUTS":
            b.drive_fields(name, estop=self._cond_at("estop", c),
                           material=self._cond_at("material", c),
                           limit_min=self._cond_at("limit_min", c) & n_mask,
                           limit_max=self._cond_at("limit_max", c) & n_mask,
                           alarm=self._cond_at("alarm", c) & n_mask)
        elif name == "MATERIAL_EVENT":
            b.drive(name, h["material_event"])

