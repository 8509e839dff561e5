"""The motion core's register map, as data: the single source of truth.

The HDL register bank (``hdl.csr``), the golden model (``sim.model.regbank``), the host driver and
the generated documentation (``docs/regmap.md``, ``docs/packmotion_regs.h``, ``docs/regmap.json``,
written by ``python -m sim.gen_regmap``) are all built from :data:`REGMAP`.

32-bit registers at byte offsets. Access kinds (:class:`Access`):

``R``    read-only, driven by the fabric; writes answer an error and change nothing.
``RW``   written by the host, read back; the fabric sees the stored value.
``W1C``  sticky flags set by the fabric; writing 1 clears a bit, 0 leaves it. A set and a clear
         in the same clock cycle: the set wins (a hardware event is never lost).
``WS``   write strobe: a write gives a one-cycle pulse carrying the written value; reads 0.

64-bit quantities are split into ``<NAME>_LO`` / ``<NAME>_HI`` at consecutive offsets
(:class:`WideValue`). Reads are atomic: reading ``_LO`` latches the high half into a shadow that
the next read of ``_HI`` returns, so read LO first, then HI. Writes of ``RW`` pairs are atomic
too: a write of ``_LO`` is held back and takes effect together with the next write of ``_HI``, so
write LO first, then HI (``_LO`` reads back the value in effect, not the held one).

Partial writes (AXI WSTRB): only the enabled bytes change (read-modify-write inside the bank);
a strobe register fires on any enabled byte and carries 0 in the disabled ones.

The data model (:class:`Access`, :class:`Field`, :class:`Register`, :class:`WideValue`,
:class:`RegisterMap`, :class:`RegMapError`) is in :mod:`sw.regmap_types` and re-exported here;
this module holds the concrete map.
"""

from __future__ import annotations

from collections.abc import Mapping

from sw.regmap_types import Access, Field, Register, RegisterMap, RegMapError, WideValue

__all__ = [
    "AXIS_BASE",
    "AXIS_STRIDE",
    "MAX_AXES",
    "REGMAP",
    "Access",
    "Field",
    "RegMapError",
    "Register",
    "RegisterMap",
    "WideValue",
    "build_regmap",
]

AXIS_BASE = 0x100
"""Byte offset of axis 0's register block."""
AXIS_STRIDE = 0x80
"""Bytes between consecutive axis blocks (32 words: room for more per-axis registers)."""
MAX_AXES = 8
"""The INPUTS / ENABLE layouts give each per-axis field 8 bits, so at most 8 axes."""

# --- the map ---------------------------------------------------------------------------------

_FAULTS = (
    ("estop", "E-stop input active (latched until released and cleared)"),
    ("limit", "a limit switch tripped (axis and side in FAULT_CAUSE)"),
    ("alarm", "a servo alarm input active (axis in FAULT_CAUSE)"),
    ("watchdog", "no WDT_KICK write within WDT_PERIOD"),
    ("wiring", "both limit switches of one axis active at once"),
    ("underrun", "segment FIFO ran dry while moving (controlled stop performed)"),
    ("overflow", "SEG_DATA write refused: FIFO full"),
    ("bad_value", "a record or jog velocity beyond VMAX was refused"),
    ("timing_wait", "a step was delayed to honour step/dir timing"),
)


_FAULT_BIT = {name: i for i, (name, _) in enumerate(_FAULTS)}


def _flags(names: tuple[tuple[str, str], ...], prefix: str = "", reset: int = 0) -> list[Field]:
    return [
        Field(n, i, 1, reset=(reset >> i) & 1, doc=prefix + d) for i, (n, d) in enumerate(names)
    ]


def _per_axis_fields(
    axes: int, resets: Mapping[str, int], docs: Mapping[str, str],
    estop_access: Access | None = None,
) -> list[Field]:
    """The INPUTS layout: estop bit 0, material bit 1, per-axis bytes at 8 / 16 / 24."""
    return [
        Field("estop", 0, 1, access=estop_access, reset=resets["estop"], doc=docs["estop"]),
        Field("material", 1, 1, reset=resets["material"], doc=docs["material"]),
        Field("limit_min", 8, axes, reset=resets["limit"], doc=docs["limit_min"]),
        Field("limit_max", 16, axes, reset=resets["limit"], doc=docs["limit_max"]),
        Field("alarm", 24, axes, reset=resets["limit"], doc=docs["alarm"]),
    ]


def _reg(name: str, offset: int, access: Access, fields: list[Field], doc: str, **kw) -> Register:
    return Register(name, offset, access, tuple(fields), None, doc, **kw)


def _wide(
    name: str, offset: int, access: Access, doc: str, *, signed: bool = False, reset: int = 0,
    axis: int | None = None,
) -> list[Register]:
    lo_reset = reset & 0xFFFF_FFFF
    hi_reset = (reset >> 32) & 0xFFFF_FFFF
    if signed:
        hi_reset = hi_reset - (1 << 32) if hi_reset >> 31 else hi_reset
    return [
        _reg(f"{name}_LO", offset, access, [Field("value", 0, 32, reset=lo_reset,
             doc="bits 31..0")], f"{doc} (low word; read LO first)", axis=axis, wide=name, half=0),
        _reg(f"{name}_HI", offset + 4, access, [Field("value", 0, 32, reset=hi_reset,
             doc="bits 63..32", signed=signed)], f"{doc} (high word)", axis=axis, wide=name,
             half=1),
    ]


def _global_block(axes: int) -> list[Register]:
    R, RW, W1C, WS = Access.R, Access.RW, Access.W1C, Access.WS
    all_axes = (1 << axes) - 1
    input_docs = {
        "estop": "E-stop", "material": "material sensor",
        "limit_min": "per axis: min limit switch (bit n = axis n)",
        "limit_max": "per axis: max limit switch", "alarm": "per axis: servo alarm",
    }
    irq = [*_FAULTS, ("material", "material sensor event"), ("fifo_low", "FIFO below low water")]
    return [
        _reg("ID", 0x000, R, [Field("id", 0, 32, reset=0x504B4D43, doc='"PKMC"')],
             "Identifies the core; constant"),
        _reg("VERSION", 0x004, R, [Field("minor", 0, 16, reset=1, doc="minor version"),
             Field("major", 16, 16, reset=0, doc="major version")], "Register map version"),
        _reg("CONFIG", 0x008, R, [
            Field("axes", 0, 8, reset=axes, doc="number of axes"),
            Field("fifo_depth_log2", 8, 8, reset=8, doc="segment FIFO depth = 2**n records"),
            Field("tick_log2", 16, 8, reset=10, doc="interpolator tick = every 2**n clocks"),
            Field("frac_bits", 24, 8, reset=34,
                  doc="fraction bits of the internal position accumulator [steps]"),
        ], "Hardware parameters the host reads to adapt"),
        _reg("CLK_HZ", 0x00C, R, [Field("hz", 0, 32, reset=50_000_000, doc="[Hz]")],
             "Core clock frequency [Hz]"),
        _reg("CTRL", 0x010, WS, [
            Field("start", 0, 1, doc="begin executing queued records"),
            Field("stop", 1, 1, doc="controlled stop at STOP_DECEL"),
            Field("abort", 2, 1, doc="immediate stop and FIFO flush"),
        ], "Motion commands (strobes)"),
        _reg("STATUS", 0x014, R, [
            Field("state", 0, 2, doc="motion state",
                  enum={"idle": 0, "running": 1, "ramping": 2, "stopping": 3}),
            Field("fifo_empty", 2, 1, reset=1, doc="segment FIFO empty"),
            Field("fifo_full", 3, 1, doc="segment FIFO full"),
            Field("fault", 4, 1, doc="any FAULT bit set"),
            Field("estop_in", 5, 1, doc="conditioned E-stop input active"),
            Field("enabled", 6, 1, doc="any axis enable output high"),
            Field("jogging", 7, 1, doc="any axis jogging"),
        ], "Core status"),
        _reg("FAULT", 0x018, W1C, _flags(_FAULTS), "Sticky faults; write 1 to clear"),
        _reg("FAULT_CAUSE", 0x01C, R, [
            Field("source", 0, 5, doc="0 = none, else FAULT bit index + 1"),
            Field("axis", 8, 4, doc="axis of a limit / alarm fault"),
            Field("side", 12, 1, doc="limit side: 0 = min, 1 = max"),
        ], "First fault since the last clear"),
        # Underrun resets to a controlled stop: the FIFO running dry at speed must not stop the
        # axes dead (the datapath starts that stop itself; an immediate reaction would cut it).
        _reg("FAULT_REACTION", 0x020, RW, _flags(_FAULTS, "reaction to: ",
                                                  reset=1 << _FAULT_BIT["underrun"]),
             "Per fault source: 0 = immediate stop, 1 = controlled stop"),
        _reg("IRQ_ENABLE", 0x024, RW, _flags(tuple(irq)), "Interrupt enable, one bit per source"),
        _reg("IRQ_STATUS", 0x028, R, _flags(tuple(irq)), "Pending interrupt sources"),
        _reg("FIFO_LEVEL", 0x02C, R, [Field("records", 0, 16, doc="queued [records]")],
             "Segment FIFO fill level (whole records only)"),
        _reg("FIFO_LOW_WATER", 0x030, RW, [Field("records", 0, 16, reset=32,
             doc="fifo_low when the level falls below [records]")], "FIFO low-water mark"),
        _reg("SEG_DATA", 0x034, WS, [Field("word", 0, 32, doc="segment record word")],
             "Push one word of a segment record into the FIFO"),
        _reg("SEG_DONE", 0x038, R, [Field("records", 0, 32, doc="[records]")],
             "Segment records completed since reset"),
        *_wide("TICKS", 0x03C, R, "Interpolator tick counter [ticks]"),
        _reg("WDT_PERIOD", 0x044, RW, [Field("cycles", 0, 32, doc="[clock cycles], 0 = off")],
             "Watchdog period"),
        _reg("WDT_KICK", 0x048, WS, [Field("kick", 0, 32, doc="any value")],
             "Watchdog heartbeat: the ONLY register that pets the watchdog"),
        _reg("INPUTS", 0x04C, R, _per_axis_fields(
            axes, {"estop": 0, "material": 0, "limit": 0}, input_docs),
             "Conditioned input levels (1 = active)"),
        _reg("INPUT_POLARITY", 0x050, RW, _per_axis_fields(
            axes, {"estop": 1, "material": 0, "limit": all_axes},
            {**{k: v + ": 1 = active-low" for k, v in input_docs.items()},
             "estop": "E-stop: always active-low, hard-wired (a broken wire must stop)"},
            estop_access=Access.R),
             "Input polarity; active-low by default where a broken wire must read as a fault"),
        _reg("DEBOUNCE", 0x054, RW, [Field("cycles", 0, 24, reset=100,
             doc="[clock cycles] a level must be stable before it is accepted")],
             "Input debounce time"),
        _reg("MATERIAL_EVENT", 0x058, W1C, [Field("event", 0, 1, doc="material sensor rose")],
             "Sticky material-sensor event; write 1 to clear"),
        _reg("OUTPUTS", 0x05C, RW, [Field("gripper", 0, 1, doc="gripper output")],
             "General outputs"),
        _reg("ENABLE", 0x060, RW, [Field("axes", 0, axes, doc="bit n: enable request axis n")],
             "Per-axis drive enable request (gated by the interlocks)"),
        _reg("FAULT_STOP_ENABLE", 0x064, RW, _flags(_FAULTS, "stops motion: ", reset=0x0FF),
             "Per fault source: 1 = the fault stops motion, 0 = flag and IRQ only (E-stop always "
             "stops)"),
        *_wide("RUN_TICK", 0x068, R,
               "TICKS count when the last program's first record loaded (its tick 0 ran in "
               "cycle RUN_TICK * 2**tick_log2 - 1); 0 before any"),
    ]


def _axis_block(axis: int) -> list[Register]:
    R, RW, WS = Access.R, Access.RW, Access.WS
    base = AXIS_BASE + AXIS_STRIDE * axis
    p = f"AXIS{axis}_"

    def timing(name: str, off: int, reset: int, doc: str) -> Register:
        return _reg(p + name, base + off, RW, [Field("cycles", 0, 16, reset=reset,
                    doc="[clock cycles]")], doc, axis=axis)

    return [
        _reg(p + "POS", base + 0x00, R, [Field("steps", 0, 32, signed=True, doc="[steps]")],
             "Emitted step position", axis=axis),
        *_wide(p + "VEL", base + 0x04, R, "Current velocity, DDS increment per tick",
               signed=True, axis=axis),
        timing("STEP_LEN", 0x0C, 10, "Step pulse high time"),
        timing("STEP_SPACE", 0x10, 10, "Minimum step low time"),
        timing("DIR_SETUP", 0x14, 20, "Direction setup before a step edge"),
        timing("DIR_HOLD", 0x18, 20, "Direction hold after a step edge"),
        _reg(p + "JOG_VEL", base + 0x1C, RW, [Field("value", 0, 32, signed=True,
             doc="[steps/tick] format VELOCITY (sw.formats), 22 fraction bits")],
             "Jog target velocity (beyond VMAX: refused at jog_start, bad_value)", axis=axis),
        _reg(p + "JOG_ACCEL", base + 0x20, RW, [Field("value", 0, 32,
             doc="[steps/tick^2] format ACCEL, 28 fraction bits; 0 = no limit")],
             "Jog acceleration limit", axis=axis),
        _reg(p + "JOG_JERK", base + 0x24, RW, [Field("value", 0, 32,
             doc="[steps/tick^3] format JERK, 34 fraction bits; 0 = trapezoid")],
             "Jog jerk limit", axis=axis),
        _reg(p + "STOP_DECEL", base + 0x28, RW, [Field("value", 0, 32,
             doc="[steps/tick^2] format ACCEL; 0 = stop within one tick")],
             "Controlled-stop deceleration", axis=axis),
        _reg(p + "VMAX", base + 0x2C, RW, [Field("value", 0, 32,
             doc="[steps/tick] format VMAX, 22 fraction bits; reset 0: nothing moves until set")],
             "Largest |velocity increment| accepted (records and jogs beyond it: bad_value)",
             axis=axis),
        _reg(p + "AXIS_CTRL", base + 0x30, WS, [
            Field("jog_start", 0, 1, doc="start jogging toward JOG_VEL"),
            Field("jog_stop", 1, 1, doc="ramp the jog target to zero"),
        ], "Axis commands (strobes)", axis=axis),
        _reg(p + "AXIS_STATUS", base + 0x34, R, [
            Field("moving", 0, 1, doc="velocity non-zero"),
            Field("dir", 1, 1, doc="direction output"),
            Field("limit_min", 2, 1, doc="min limit active"),
            Field("limit_max", 3, 1, doc="max limit active"),
            Field("alarm", 4, 1, doc="servo alarm active"),
            Field("inhibit_pos", 5, 1, doc="motion toward + blocked"),
            Field("inhibit_neg", 6, 1, doc="motion toward - blocked"),
            Field("enabled", 7, 1, doc="enable output high"),
        ], "Axis status", axis=axis),
    ]


def build_regmap(axes: int = 4) -> RegisterMap:
    """The register map for ``axes`` axes (1..:data:`MAX_AXES`)."""
    if isinstance(axes, bool) or not isinstance(axes, int) or not 1 <= axes <= MAX_AXES:
        raise RegMapError(f"Axis count must be an integer in 1..{MAX_AXES}, not {axes!r}")
    regs = _global_block(axes)
    for axis in range(axes):
        regs += _axis_block(axis)
    return RegisterMap(regs, axes)


REGMAP = build_regmap(4)
"""The 4-axis map of the packaging robot's core."""
