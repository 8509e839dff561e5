"""The host's register-level driver of the motion core, built on :mod:`sw.regmap`.

Everything the ARM does to the fabric goes through :class:`MotionDriver` over a
:class:`sw.bus.RegisterBus`, so the same code drives the golden model, the RTL under cocotb, or
real hardware. Physical units at this boundary (steps, steps/s, steps/s², seconds); the driver
converts to the per-tick fixed-point formats of :mod:`sw.formats` using the tick rate it reads
from the core.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

from sw import formats
from sw.bus import RegisterBus
from sw.regmap import REGMAP, Register, RegisterMap

__all__ = ["AxisConfig", "CoreInfo", "DriverError", "MotionDriver", "StreamReport"]

CORE_ID = 0x504B4D43
FAULT_NAMES = tuple(f.name for f in REGMAP.by_name("FAULT").fields)
REACTIONS = ("immediate", "controlled")


class DriverError(RuntimeError):
    """The fabric is not what the driver expects, a value is out of range, or motion faulted."""


@dataclass(frozen=True)
class CoreInfo:
    """Hardware parameters read from ``ID`` / ``CONFIG`` / ``CLK_HZ``."""

    axes: int
    clk_hz: int
    tick_log2: int
    fifo_depth_records: int
    version: tuple[int, int]

    @property
    def tick_hz(self) -> float:
        """Interpolator ticks per second [Hz]."""
        return self.clk_hz / 2**self.tick_log2


@dataclass(frozen=True)
class AxisConfig:
    """Per-axis settings in physical units.

    Attributes
    ----------
    step_len, step_space, dir_setup, dir_hold : int
        Step/dir timing [clock cycles], 1..65535.
    max_rate_steps_s : float
        Largest step rate the core accepts for this axis [steps/s] (records beyond: bad_value).
    stop_decel_steps_s2 : float
        Controlled-stop deceleration [steps/s²].
    """

    step_len: int = 10
    step_space: int = 10
    dir_setup: int = 20
    dir_hold: int = 20
    max_rate_steps_s: float = 2_000_000.0
    stop_decel_steps_s2: float = 1.0e6


@dataclass
class StreamReport:
    """What :meth:`MotionDriver.play` saw."""

    words_pushed: int = 0
    polls: int = 0
    min_level_records: int | None = None
    faults: tuple[str, ...] = ()


class MotionDriver:
    """Register-level access to one motion core.

    Parameters
    ----------
    bus : RegisterBus
        Any backend (golden model, RTL, hardware).
    regmap : RegisterMap
        The map the fabric was built from (default :data:`sw.regmap.REGMAP`).
    """

    def __init__(self, bus: RegisterBus, regmap: RegisterMap = REGMAP) -> None:
        self.bus = bus
        self.regmap = regmap
        self.info: CoreInfo | None = None

    # --- raw access ------------------------------------------------------------------------

    def _reg(self, name: str) -> Register:
        return self.regmap.by_name(name)

    async def write(self, name: str, **fields: int) -> None:
        """Write register ``name`` with the given field values (others 0)."""
        reg = self._reg(name)
        await self.bus.write(reg.offset, reg.pack(**fields))

    async def read(self, name: str) -> dict[str, int]:
        """Read register ``name`` and unpack its fields."""
        reg = self._reg(name)
        return reg.unpack(await self.bus.read(reg.offset))

    async def write_wide(self, name: str, value: int) -> None:
        """Write a 64-bit pair: LO first, then HI (the pair takes effect on the HI write)."""
        wide = self.regmap.wide[name]
        lo, hi = wide.split(value)
        await self.bus.write(wide.lo.offset, lo)
        await self.bus.write(wide.hi.offset, hi)

    async def read_wide(self, name: str) -> int:
        """Read a 64-bit pair atomically: LO (latches HI), then HI."""
        wide = self.regmap.wide[name]
        lo = await self.bus.read(wide.lo.offset)
        hi = await self.bus.read(wide.hi.offset)
        return wide.join(lo, hi)

    # --- identification and configuration --------------------------------------------------

    async def connect(self) -> CoreInfo:
        """Check the core's identity and read its hardware parameters."""
        ident = await self.bus.read(self._reg("ID").offset)
        if ident != CORE_ID:
            raise DriverError(f"ID register reads 0x{ident:08x}, expected 0x{CORE_ID:08x} (PKMC)")
        ver = await self.read("VERSION")
        cfg = await self.read("CONFIG")
        clk = (await self.read("CLK_HZ"))["hz"]
        if cfg["axes"] != self.regmap.axes:
            raise DriverError(f"core has {cfg['axes']} axes, the register map {self.regmap.axes}")
        self.info = CoreInfo(
            axes=cfg["axes"], clk_hz=clk, tick_log2=cfg["tick_log2"],
            fifo_depth_records=1 << cfg["fifo_depth_log2"], version=(ver["major"], ver["minor"]),
        )
        return self.info

    def _core(self) -> CoreInfo:
        if self.info is None:
            raise DriverError("call connect() first")
        return self.info

    def _axis(self, axis: int) -> int:
        if isinstance(axis, bool) or not isinstance(axis, int) or not 0 <= axis < self.regmap.axes:
            raise DriverError(f"axis must be an integer in 0..{self.regmap.axes - 1}, not {axis!r}")
        return axis

    def per_tick(self, fmt: formats.FixedFormat, value: float, power: int, field: str) -> int:
        """``value`` [steps/s^power] → raw integer of ``fmt`` [steps/tick^power], range-checked."""
        if not math.isfinite(value):
            raise DriverError(f"{field} must be finite, not {value!r}")
        try:
            return fmt.to_int(value / self._core().tick_hz**power)
        except ValueError as exc:
            raise DriverError(f"{field}: {exc}") from None

    async def configure_axis(self, axis: int, cfg: AxisConfig) -> None:
        """Step timing, maximum rate and stop deceleration of one axis."""
        a = self._axis(axis)
        for name in ("step_len", "step_space", "dir_setup", "dir_hold"):
            v = getattr(cfg, name)
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 65535:
                raise DriverError(f"axes[{a}].{name} must be an integer in 1..65535 cycles, "
                                  f"not {v!r}")
        timing_rate = self._core().clk_hz / (cfg.step_len + cfg.step_space)
        if not cfg.max_rate_steps_s <= timing_rate:
            raise DriverError(
                f"axes[{a}].max_rate_steps_s = {cfg.max_rate_steps_s:g} steps/s exceeds the "
                f"{timing_rate:g} steps/s the step timing allows (clock / (step_len + "
                f"step_space) = {self._core().clk_hz} / {cfg.step_len + cfg.step_space})")
        await self.write(f"AXIS{a}_STEP_LEN", cycles=cfg.step_len)
        await self.write(f"AXIS{a}_STEP_SPACE", cycles=cfg.step_space)
        await self.write(f"AXIS{a}_DIR_SETUP", cycles=cfg.dir_setup)
        await self.write(f"AXIS{a}_DIR_HOLD", cycles=cfg.dir_hold)
        vmax = self.per_tick(formats.VMAX, cfg.max_rate_steps_s, 1, f"axes[{a}].max_rate_steps_s")
        decel = self.per_tick(formats.ACCEL, cfg.stop_decel_steps_s2, 2,
                              f"axes[{a}].stop_decel_steps_s2")
        if decel <= 0:
            raise DriverError(f"axes[{a}].stop_decel_steps_s2 must be > 0, not "
                              f"{cfg.stop_decel_steps_s2!r}")
        await self.write(f"AXIS{a}_VMAX", value=vmax)
        await self.write(f"AXIS{a}_STOP_DECEL", value=decel)

    async def configure_faults(self, reactions: Mapping[str, str]) -> None:
        """Per fault source ``immediate`` or ``controlled`` stop; unnamed sources: immediate."""
        bits = {}
        for name, how in reactions.items():
            if name not in FAULT_NAMES:
                raise DriverError(f"fault reaction: unknown source {name!r}; "
                                  f"allowed: {', '.join(FAULT_NAMES)}")
            if how not in REACTIONS:
                raise DriverError(f"fault reaction for {name} must be one of "
                                  f"{', '.join(REACTIONS)}, not {how!r}")
            bits[name] = int(how == "controlled")
        await self.write("FAULT_REACTION", **bits)

    async def configure_inputs(self, debounce_cycles: int) -> None:
        if not isinstance(debounce_cycles, int) or not 0 <= debounce_cycles < 1 << 24:
            raise DriverError(f"debounce must be an integer in 0..{(1 << 24) - 1} cycles, "
                              f"not {debounce_cycles!r}")
        await self.write("DEBOUNCE", cycles=debounce_cycles)

    async def set_enable(self, mask: int) -> None:
        await self.write("ENABLE", axes=mask)

    async def set_gripper(self, closed: bool) -> None:
        await self.write("OUTPUTS", gripper=int(bool(closed)))

    async def set_watchdog(self, period_s: float) -> None:
        """Program the watchdog period [s]; 0 disables it."""
        longest_s = ((1 << 32) - 1) / self._core().clk_hz
        if not math.isfinite(period_s) or not 0 <= period_s <= longest_s:
            raise DriverError(f"watchdog period must be in 0..{longest_s:g} s, not {period_s!r}")
        cycles = round(period_s * self._core().clk_hz)
        await self.write("WDT_PERIOD", cycles=cycles)

    async def kick(self) -> None:
        """Pet the watchdog (only this register does)."""
        await self.write("WDT_KICK", kick=0x600D)

    # --- motion ------------------------------------------------------------------------------

    async def start(self) -> None:
        await self.write("CTRL", start=1)

    async def stop(self) -> None:
        await self.write("CTRL", stop=1)

    async def abort(self) -> None:
        await self.write("CTRL", abort=1)

    async def fifo_level(self) -> int:
        """Queued whole records."""
        return (await self.read("FIFO_LEVEL"))["records"]

    async def push_words(self, words: Sequence[int]) -> None:
        reg = self._reg("SEG_DATA")
        for w in words:
            await self.bus.write(reg.offset, w)

    async def play(
        self,
        words: Sequence[int],
        record_words: int,
        *,
        poll_s: float = 0.005,
        kick: bool = True,
        on_poll: Callable[[int, int], None] | None = None,
    ) -> StreamReport:
        """Stream packed records, start, keep the FIFO topped up until all are queued.

        Fills the FIFO, starts, then every ``poll_s`` reads the level, pets the watchdog and
        pushes whole records into the free space: never more than fits (no overflow), refilled
        long before it runs dry as long as ``poll_s`` is shorter than the FIFO's duration.
        Returns when every word is queued; call :meth:`wait_idle` for the end of motion.
        Raises :class:`DriverError` if a fault appears while streaming.
        """
        if len(words) % record_words:
            raise DriverError(f"{len(words)} words is not a whole number of "
                              f"{record_words}-word records")
        depth = self._core().fifo_depth_records
        report = StreamReport()
        pos = 0
        started = False
        while pos < len(words):
            level = await self.fifo_level()
            report.polls += 1
            if started:
                report.min_level_records = level if report.min_level_records is None else min(
                    report.min_level_records, level)
            # A record still being written is not counted by FIFO_LEVEL; we only push whole
            # records between polls, so none is.
            n = min((depth - level) * record_words, len(words) - pos)
            await self.push_words(words[pos : pos + n])
            pos += n
            report.words_pushed = pos
            if not started:
                await self.start()
                started = True
            if kick:
                await self.kick()
            faults = await self.stopping_faults()
            if faults:
                report.faults = tuple(sorted(faults))
                raise DriverError(f"fault while streaming: {', '.join(report.faults)}")
            if on_poll:
                on_poll(pos, len(words))
            if pos < len(words):
                await self.bus.sleep(poll_s)
        return report

    async def jog(self, axis: int, velocity_steps_s: float, accel_steps_s2: float,
                  jerk_steps_s3: float = 0.0) -> None:
        """Ramp axis ``axis`` toward ``velocity_steps_s`` (trapezoid, S-curve if jerk > 0)."""
        a = self._axis(axis)
        vel = self.per_tick(formats.VELOCITY, velocity_steps_s, 1, "jog velocity_steps_s")
        acc = self.per_tick(formats.ACCEL, accel_steps_s2, 2, "jog accel_steps_s2")
        jerk = self.per_tick(formats.JERK, jerk_steps_s3, 3, "jog jerk_steps_s3")
        if acc <= 0:
            raise DriverError(f"jog accel_steps_s2 must be > 0, not {accel_steps_s2!r}")
        await self.write(f"AXIS{a}_JOG_VEL", value=vel)
        await self.write(f"AXIS{a}_JOG_ACCEL", value=acc)
        await self.write(f"AXIS{a}_JOG_JERK", value=jerk)
        await self.write(f"AXIS{a}_AXIS_CTRL", jog_start=1)

    async def jog_stop(self, axis: int) -> None:
        await self.write(f"AXIS{self._axis(axis)}_AXIS_CTRL", jog_stop=1)

    # --- observation -------------------------------------------------------------------------

    async def position(self, axis: int) -> int:
        """Emitted step position of ``axis`` [steps]."""
        return (await self.read(f"AXIS{self._axis(axis)}_POS"))["steps"]

    async def positions(self) -> list[int]:
        return [await self.position(a) for a in range(self.regmap.axes)]

    async def velocity_steps_s(self, axis: int) -> float:
        """Current commanded velocity of ``axis`` [steps/s] (the DDS increment per tick)."""
        raw = await self.read_wide(f"AXIS{self._axis(axis)}_VEL")
        return formats.VEL_ACC.lsb * raw * self._core().tick_hz

    async def status(self) -> dict[str, int]:
        return await self.read("STATUS")

    async def faults(self) -> set[str]:
        """Names of the sticky fault bits that are set."""
        return {k for k, v in (await self.read("FAULT")).items() if v}

    async def stopping_faults(self) -> set[str]:
        """The set fault bits that stop motion (``FAULT_STOP_ENABLE``; E-stop always does).

        The others (by default ``timing_wait``: a step was delayed to honour the step/dir
        timing) are warnings: latched and reported, but motion goes on."""
        stops = await self.read("FAULT_STOP_ENABLE")
        return {n for n in await self.faults() if n == "estop" or stops.get(n)}

    async def fault_cause(self) -> dict[str, int]:
        return await self.read("FAULT_CAUSE")

    async def clear_faults(self, names: Sequence[str] | None = None) -> set[str]:
        """Write 1 to the named (default: all) fault bits; returns the bits still set after."""
        names = FAULT_NAMES if names is None else tuple(names)
        for n in names:
            if n not in FAULT_NAMES:
                raise DriverError(f"unknown fault {n!r}; allowed: {', '.join(FAULT_NAMES)}")
        await self.write("FAULT", **dict.fromkeys(names, 1))
        return await self.faults()

    async def wait_idle(self, timeout_s: float, poll_s: float = 0.01, kick: bool = True) -> float:
        """Poll until the core is idle; returns the host time waited [s]."""
        waited = 0.0
        while True:
            st = await self.status()
            if st["state"] == 0:
                return waited
            if waited >= timeout_s:
                raise DriverError(f"core still busy (state {st['state']}) after {timeout_s:g} s")
            if kick:
                await self.kick()
            await self.bus.sleep(poll_s)
            waited += poll_s
