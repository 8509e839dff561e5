"""pytest entry for the AXI4-Lite slave + CSR bank cocotb tests (``cocotb_tests.axil_tb``)."""

from __future__ import annotations

import json

import pytest
from amaranth.hdl import Cat, Module, Signal
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from cocotb_tests.axil_tb import TICKS_START, UNDRIVEN, tied_word
from hdl.axi_lite import AXI4LiteSlave, axil_members, forward_axil
from hdl.csr import CSRBank
from sim.runner import run_cocotb
from sw.regmap import REGMAP, Access

ADDR_WIDTH = 12  # 4 KiB window, byte addresses


def _ws_regs() -> list:
    return [r for r in REGMAP if any(r.field_access(f) is Access.WS for f in r.fields)]


def _w1c_regs() -> list:
    return [r for r in REGMAP if any(r.field_access(f) is Access.W1C for f in r.fields)]


class AxilBankTop(wiring.Component):
    """Test wrapper: AXI4-Lite slave + CSR bank, fabric side tied to test values.

    Members
    -------
    s_axil_* : the AXI4-Lite slave ports
    ticks_run : In(1)
        Count ``TICKS`` up by one per clock from ``TICKS_START`` (frozen when low).
    set_<reg> : In(32)
        W1C set bits of each W1C register, in the register's word layout.
    stb_count_<reg> : Out(16)
        Strobe pulses seen from each strobe register.
    stb_word_<reg> : Out(32)
        The word (strobe fields in place) carried by the last pulse.
    """

    def __init__(self, full_rate: bool = True) -> None:
        self.full_rate = full_rate
        members = dict(axil_members(ADDR_WIDTH))
        members["ticks_run"] = In(1)
        for reg in _w1c_regs():
            members[f"set_{reg.name.lower()}"] = In(32)
        for reg in _ws_regs():
            members[f"stb_count_{reg.name.lower()}"] = Out(16)
            members[f"stb_word_{reg.name.lower()}"] = Out(32)
        super().__init__(members)

    def elaborate(self, platform: object) -> Module:
        m = Module()
        m.submodules.bank = bank = CSRBank(REGMAP, ADDR_WIDTH - 2, predecoded_writes=True)
        m.submodules.axi = axi = AXI4LiteSlave(ADDR_WIDTH, bank, full_rate=self.full_rate)
        wiring.connect(m, axi.csr, bank.bus)
        forward_axil(m, self, axi)

        ticks = Signal(64, init=TICKS_START)
        with m.If(self.ticks_run):
            m.d.sync += ticks.eq(ticks + 1)
        m.d.comb += bank.ticks.value.eq(ticks)
        for reg in REGMAP:
            if reg.name in UNDRIVEN:
                continue
            word = tied_word(reg.name)
            if reg.wide is not None:
                if reg.access is Access.R and reg.half == 0:
                    wide = REGMAP.wide[reg.wide]
                    value = tied_word(wide.lo.name) | tied_word(wide.hi.name) << 32
                    m.d.comb += bank.port(reg.wide).value.eq(value)
                continue
            group = bank.port(reg.name)
            for f in reg.fields:
                acc = reg.field_access(f)
                if acc is Access.R:
                    m.d.comb += getattr(group, f.name).eq((word >> f.offset) & ((1 << f.width) - 1))
                elif acc is Access.W1C:
                    bits = getattr(self, f"set_{reg.name.lower()}")[f.offset:f.offset + f.width]
                    m.d.comb += getattr(group, f.name + "_set").eq(bits)
            if any(reg.field_access(f) is Access.WS for f in reg.fields):
                count = getattr(self, f"stb_count_{reg.name.lower()}")
                last = getattr(self, f"stb_word_{reg.name.lower()}")
                parts = []
                pos = 0
                for f in sorted(reg.fields, key=lambda f: f.offset):
                    if reg.field_access(f) is not Access.WS:
                        continue
                    if f.offset > pos:
                        parts.append(Signal(f.offset - pos))
                    parts.append(getattr(group, f.name))
                    pos = f.offset + f.width
                with m.If(group.stb):
                    m.d.sync += [count.eq(count + 1), last.eq(Cat(*parts))]
        return m


def _run(name: str, testcase: str | None, env: dict[str, str] | None = None,
         full_rate: bool = True) -> object:
    env = {**(env or {}), "AXIL_FULL_RATE": str(int(full_rate))}
    return run_cocotb(name, AxilBankTop(full_rate), "cocotb_tests.axil_tb", testcase=testcase,
                      extra_env=env)


# both slaves: with two-entry skid buffers (full rate) and with one-entry buffers (the
# area-first build's: a beat every second cycle per channel)
RATES = pytest.mark.parametrize("full_rate", [True, False], ids=["full_rate", "half_rate"])


@RATES
def test_axil_register_semantics(full_rate: bool) -> None:
    _run(f"axil_{int(full_rate)}",
         "reset_values,unmapped_and_read_only_answer_slverr,access_kinds,"
         "wstrb_partial_writes_and_channel_order,wide_reads_are_atomic,"
         "back_to_back_throughput,concurrent_reads_and_writes,"
         "backpressure_on_every_channel", full_rate=full_rate)


@RATES
def test_axil_fuzz(full_rate: bool) -> None:
    build = _run(f"axil_fuzz_{int(full_rate)}", "random_fuzz_against_model",
                 {"FUZZ_N": "2000", "FUZZ_SEED": "1"}, full_rate=full_rate)
    figures = json.loads((build / "fuzz.json").read_text())
    print("fuzz:", figures)
    assert figures["transactions"] >= 2000 and figures["mismatches"] == 0, figures


@pytest.mark.slow
def test_axil_fuzz_long() -> None:
    build = _run("axil_fuzz_long", "random_fuzz_against_model",
                 {"FUZZ_N": "10000", "FUZZ_SEED": "2"})
    figures = json.loads((build / "fuzz.json").read_text())
    print("fuzz:", figures)
    assert figures["transactions"] >= 10_000 and figures["mismatches"] == 0, figures
