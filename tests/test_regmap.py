"""The register map as data: layout, validation, pack / unpack and their errors."""

from __future__ import annotations

import pytest

from sw.regmap import (
    AXIS_BASE,
    AXIS_STRIDE,
    REGMAP,
    Access,
    Field,
    Register,
    RegisterMap,
    RegMapError,
    build_regmap,
)


def test_fixed_identity_and_key_offsets() -> None:
    assert REGMAP.by_name("ID").offset == 0x000
    assert REGMAP.by_name("ID").reset == 0x504B4D43
    assert REGMAP.by_name("ID").reset.to_bytes(4, "big") == b"PKMC"
    assert REGMAP.by_name("CTRL").access is Access.WS
    assert REGMAP.by_name("FAULT").access is Access.W1C
    assert REGMAP.by_name("AXIS0_POS").offset == 0x100
    assert REGMAP.by_name("AXIS3_POS").offset == 0x100 + 3 * 0x80
    assert REGMAP.by_name("TICKS_HI").offset == REGMAP.by_name("TICKS_LO").offset + 4


def test_step_timing_resets_are_safe_nonzero() -> None:
    expected = {"STEP_LEN": 10, "STEP_SPACE": 10, "DIR_SETUP": 20, "DIR_HOLD": 20}
    for axis in range(4):
        for name, reset in expected.items():
            reg = REGMAP.axis(axis, name)
            assert reg.access is Access.RW
            assert reg.reset == reset, f"{reg.name} resets to {reg.reset}, expected {reset}"
            assert reg.field("cycles").width >= 14


def test_axis_blocks_at_stride() -> None:
    for axis in range(4):
        for name in ("POS", "VEL_LO", "AXIS_CTRL", "AXIS_STATUS", "VMAX"):
            off0 = REGMAP.axis(0, name).offset
            assert REGMAP.axis(axis, name).offset == off0 + axis * AXIS_STRIDE
        regs = [r for r in REGMAP if r.axis == axis]
        assert all(AXIS_BASE + axis * AXIS_STRIDE <= r.offset
                   < AXIS_BASE + (axis + 1) * AXIS_STRIDE for r in regs)


def test_axis_count_is_a_parameter() -> None:
    two = build_regmap(2)
    assert two.by_name("CONFIG").unpack(two.by_name("CONFIG").reset)["axes"] == 2
    assert two.by_name("ENABLE").field("axes").width == 2
    with pytest.raises(KeyError):
        two.by_name("AXIS2_POS")
    for bad in (0, 9, 2.0, True):
        with pytest.raises(RegMapError, match=r"Axis count must be an integer in 1\.\.8"):
            build_regmap(bad)  # type: ignore[arg-type]


def test_no_overlaps_and_fields_in_32_bits() -> None:
    offsets = [r.offset for r in REGMAP]
    assert len(set(offsets)) == len(offsets)
    for r in REGMAP:
        used = 0
        for f in r.fields:
            assert f.offset + f.width <= 32, f"{r.name}.{f.name}"
            assert not used & f.mask, f"{r.name}.{f.name} overlaps"
            used |= f.mask


def test_pack_unpack_round_trip() -> None:
    status = REGMAP.by_name("STATUS")
    word = status.pack(state=2, fault=1, jogging=1)
    assert word == 0b1001_0010, hex(word)
    assert status.unpack(word)["state"] == 2
    assert status.unpack(word)["fault"] == 1
    pos = REGMAP.by_name("AXIS1_POS")
    assert pos.pack(steps=-1) == 0xFFFF_FFFF
    assert pos.unpack(0x8000_0000)["steps"] == -(1 << 31)
    inputs = REGMAP.by_name("INPUTS")
    assert inputs.pack(limit_max=0b1010) == 0b1010 << 16


def test_pack_errors_name_register_field_value_and_range() -> None:
    step_len = REGMAP.by_name("AXIS2_STEP_LEN")
    with pytest.raises(RegMapError, match=r"AXIS2_STEP_LEN\.cycles must be an integer in "
                                          r"0\.\.65535, not 65536"):
        step_len.pack(cycles=65536)
    with pytest.raises(RegMapError, match=r"AXIS0_POS\.steps .* -2147483648\.\.2147483647, "
                                          r"not 2147483648"):
        REGMAP.by_name("AXIS0_POS").pack(steps=1 << 31)
    with pytest.raises(RegMapError, match=r"STATUS\.state .* not 1\.5"):
        REGMAP.by_name("STATUS").pack(state=1.5)  # type: ignore[arg-type]
    with pytest.raises(KeyError, match="CTRL has no field 'go'"):
        REGMAP.by_name("CTRL").pack(go=1)
    with pytest.raises(RegMapError, match=r"CTRL word must be an integer in 0\.\.4294967295"):
        REGMAP.by_name("CTRL").unpack(-1)
    with pytest.raises(KeyError, match="No register named 'NOPE'"):
        REGMAP.by_name("NOPE")


def test_wide_values_split_and_join() -> None:
    vel = REGMAP.wide["AXIS0_VEL"]
    assert vel.signed and vel.access is Access.R
    assert vel.split(-1) == (0xFFFF_FFFF, 0xFFFF_FFFF)
    assert vel.join(0xFFFF_FFFF, 0xFFFF_FFFF) == -1
    assert vel.split(0x1234_5678_9ABC_DEF0) == (0x9ABC_DEF0, 0x1234_5678)
    with pytest.raises(RegMapError, match=r"AXIS0_VEL must be an integer in "
                                          r"-9223372036854775808\.\.9223372036854775807"):
        vel.split(1 << 63)
    ticks = REGMAP.wide["TICKS"]
    assert not ticks.signed and ticks.access is Access.R
    assert ticks.join(1, 2) == (2 << 32) | 1


def _map(*regs: Register) -> RegisterMap:
    return RegisterMap(list(regs), axes=1)


def test_map_validation_rejects_bad_layouts() -> None:
    a = Register("A", 0x0, Access.RW, (Field("x", 0, 8),))
    with pytest.raises(RegMapError, match="offset 0x000 already used by A"):
        _map(a, Register("B", 0x0, Access.RW, (Field("x", 0, 8),)))
    with pytest.raises(RegMapError, match="offset must be a multiple of 4, not 2"):
        _map(Register("B", 0x2, Access.RW, (Field("x", 0, 8),)))
    with pytest.raises(RegMapError, match=r"B\.y: overlaps"):
        _map(Register("B", 0x4, Access.RW, (Field("x", 0, 8), Field("y", 7, 2))))
    with pytest.raises(RegMapError, match=r"B\.x: bits 30\+4 must lie inside 0\.\.31"):
        _map(Register("B", 0x4, Access.RW, (Field("x", 30, 4),)))
    with pytest.raises(RegMapError, match=r"B\.x must be an integer in 0\.\.3, not 4"):
        Register("B", 0x4, Access.RW, (Field("x", 0, 2, reset=4),))
    with pytest.raises(RegMapError, match="a strobe field must reset to 0"):
        _map(Register("B", 0x4, Access.WS, (Field("x", 0, 2, reset=1),)))
    with pytest.raises(RegMapError, match="Register name A is used twice"):
        _map(a, Register("A", 0x4, Access.RW, (Field("x", 0, 8),)))
    with pytest.raises(RegMapError, match="disagrees with its fields"):
        Register("B", 0x4, Access.RW, (Field("x", 0, 8, reset=1),), reset=2)


def test_every_reset_fits_its_fields() -> None:
    for r in REGMAP:
        assert 0 <= r.reset <= 0xFFFF_FFFF, r.name
        assert r.pack(**r.unpack(r.reset)) == r.reset, r.name
