"""The fabric configurations the co-simulation runs, and their step timing.

The hardware build is 50 MHz with a 48.8 kHz tick. Simulating many seconds of motion at 50 MHz
under an event simulator is far too slow (Icarus runs this core at about 22 k cycles/s,
``python -m bench core``), so co-simulation runs the same RTL at a lower clock with a
proportionally lower tick rate. The gateware is generic in both; the tests run it at several
settings.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

__all__ = ["COSIM", "HARDWARE", "FabricConfig"]


@dataclass(frozen=True)
class FabricConfig:
    """Core parameters plus the step/dir timing the host programs [clock cycles]."""

    clk_hz: int
    tick_log2: int
    fifo_depth: int
    step_len: int
    step_space: int
    dir_setup: int
    dir_hold: int
    area_first: int = 0  # 1: the iCE40 build's blocks (MotionCore / CoreModel area_first)

    @property
    def tick_hz(self) -> float:
        return self.clk_hz / 2**self.tick_log2

    @property
    def period_ns(self) -> int:
        return round(1e9 / self.clk_hz)

    @property
    def max_step_rate_hz(self) -> float:
        """The fastest pulse train this step timing allows [steps/s]."""
        return self.clk_hz / (self.step_len + self.step_space)

    def core_params(self) -> dict[str, int]:
        return {"clk_hz": self.clk_hz, "tick_log2": self.tick_log2, "fifo_depth": self.fifo_depth,
                "area_first": self.area_first}

    def timing(self) -> dict[str, int]:
        return {"step_len": self.step_len, "step_space": self.step_space,
                "dir_setup": self.dir_setup, "dir_hold": self.dir_hold}

    def to_json(self) -> dict[str, int]:
        return asdict(self)


HARDWARE = FabricConfig(50_000_000, 10, 256, step_len=10, step_space=10, dir_setup=20,
                        dir_hold=20)
"""50 MHz, 48.8 kHz tick, 2.5 MHz maximum step rate (10 + 10 cycles)."""

COSIM = FabricConfig(50_000, 5, 16, step_len=1, step_space=1, dir_setup=1, dir_hold=1)
"""The demo's co-simulation clock: 50 kHz, 1.5625 kHz tick, a 16-record FIFO (so the host must
refill it during the paper's trajectory). The fastest step rate the seed job's plan needs (about
9 k steps/s) is well under the 25 k steps/s this timing allows at 50 kHz. At this clock
Icarus runs the paper's job, teaching included (about 2.1 M cycles), in 1.5 to 2 minutes."""
