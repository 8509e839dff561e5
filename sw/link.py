"""Checked register access for an unreliable host ↔ fabric link (issue 5, item 12).

:class:`CheckedLink` wraps a :class:`sw.driver.MotionDriver` and detects what a link that
drops, delays or duplicates single transactions does, using only the existing register map:

- **configuration** writes are read back (the RW bits) and retried: a dropped write shows as
  a mismatch, a duplicated or delayed one is harmless;
- **reads** that time out (``BusError``) are retried (every register read here is idempotent);
- **segment words** have no read-back, so every record is *framed*: the host reads the FIFO's
  record count (``FIFO_LEVEL + SEG_DONE``, constant while records move from the queue to
  execution) after the first ``W - 1`` words (it must not have moved: a moved count means an
  extra word, a duplicate or a leftover of an earlier record) and after the last word (it
  must have grown by exactly 1: otherwise a word was lost, or the FIFO refused it). On a
  framing error the link aborts (flush, verified) and raises :class:`LinkError`, so a record
  built from the wrong words is never started;
- **start / abort** are verified through ``STATUS`` and ``FIFO_LEVEL`` and repeated if lost;
  :meth:`CheckedLink.start` returns after the first record loaded (see there);
- **heartbeat** loss is left to the fabric: the watchdog stops motion; the host sees the
  ``watchdog`` fault on its next status read and :meth:`check_faults` raises.

Known limit: a partial record left in the FIFO by a lost abort is invisible until the next
framed record (which then fails its first check); only ``CTRL.abort`` clears it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from sw import formats
from sw.bus import BusError
from sw.driver import AxisConfig, DriverError, MotionDriver
from sw.regmap import Access

__all__ = ["CheckedLink", "LinkError", "LinkStats"]


class LinkError(DriverError):
    """The link lost or duplicated a transaction and retrying did not fix it, or the fabric
    stopped because of the link (watchdog)."""


@dataclass
class LinkStats:
    """What :class:`CheckedLink` detected and repaired."""

    read_retries: int = 0
    readback_mismatches: int = 0
    framing_errors: int = 0
    start_retries: int = 0
    abort_retries: int = 0
    aborts: int = 0
    records_pushed: int = 0

    @property
    def detections(self) -> int:
        return (self.read_retries + self.readback_mismatches + self.framing_errors
                + self.start_retries + self.abort_retries)


class CheckedLink:
    """Read-back, retry and record framing around a :class:`MotionDriver`.

    Parameters
    ----------
    driver : MotionDriver
        Connected driver (``connect()`` done) whose bus may be unreliable.
    retries : int
        Attempts per operation before :class:`LinkError` (1..100, default 5).
    """

    def __init__(self, driver: MotionDriver, retries: int = 5) -> None:
        if isinstance(retries, bool) or not isinstance(retries, int) or not 1 <= retries <= 100:
            raise ValueError(f"retries must be an integer in 1..100, not {retries!r}")
        self.drv = driver
        self.retries = retries
        self.stats = LinkStats()

    def _tick_hz(self) -> float:
        if self.drv.info is None:
            raise DriverError("call connect() on the driver first")
        return self.drv.info.tick_hz

    # --- reads and verified writes ----------------------------------------------------------

    async def read(self, name: str) -> dict[str, int]:
        """Read a register, retrying reads the link loses."""
        for attempt in range(self.retries):
            try:
                return await self.drv.read(name)
            except BusError:
                if attempt == self.retries - 1:
                    raise LinkError(f"read of {name}: no answer after {self.retries} "
                                    f"attempts") from None
                self.stats.read_retries += 1
        raise AssertionError("unreachable")

    async def write_verified(self, name: str, **fields: int) -> None:
        """Write an RW register and read it back until its RW fields hold ``fields``."""
        reg = self.drv.regmap.by_name(name)
        want = reg.pack(**fields)
        mask = sum(f.mask for f in reg.fields if reg.field_access(f) is Access.RW)
        if not mask:
            raise ValueError(f"{name} has no RW field to read back")
        for _ in range(self.retries):
            await self.drv.write(name, **fields)
            got = reg.pack(**(await self.read(name)))
            if got & mask == want & mask:
                return
            self.stats.readback_mismatches += 1
        raise LinkError(f"{name}: reads 0x{got:08x}, wrote 0x{want:08x}, "
                        f"after {self.retries} attempts")

    async def configure_axis(self, axis: int, cfg: AxisConfig) -> None:
        """:meth:`MotionDriver.configure_axis`, every register verified."""
        await self.drv.configure_axis(axis, cfg)  # validates and converts; then verify
        for name in ("step_len", "step_space", "dir_setup", "dir_hold"):
            await self.write_verified(f"AXIS{axis}_{name.upper()}", cycles=getattr(cfg, name))
        vmax = self.drv.per_tick(formats.VMAX, cfg.max_rate_steps_s, 1, "max_rate_steps_s")
        decel = self.drv.per_tick(formats.ACCEL, cfg.stop_decel_steps_s2, 2,
                                  "stop_decel_steps_s2")
        await self.write_verified(f"AXIS{axis}_VMAX", value=vmax)
        await self.write_verified(f"AXIS{axis}_STOP_DECEL", value=decel)

    # --- records -----------------------------------------------------------------------------

    async def record_count(self) -> int:
        """``FIFO_LEVEL + SEG_DONE``, read so that no record boundary falls between the two."""
        for _ in range(self.retries):
            d1 = (await self.read("SEG_DONE"))["records"]
            level = (await self.read("FIFO_LEVEL"))["records"]
            d2 = (await self.read("SEG_DONE"))["records"]
            if d1 == d2:
                return level + d1
        raise LinkError("SEG_DONE kept changing while reading the record count")

    async def push_record(self, words: Sequence[int]) -> None:
        """Push one record with the framing check; on a framing error abort and raise."""
        c0 = await self.record_count()
        await self.drv.push_words(words[:-1])
        c1 = await self.record_count()
        if c1 == c0:
            await self.drv.push_words(words[-1:])
            c2 = await self.record_count()
            if c2 == c0 + 1:
                self.stats.records_pushed += 1
                return
            what = f"record count {c2 - c0:+d} after the whole record (a word was lost)"
        else:
            what = f"record count {c1 - c0:+d} before its last word (an extra word)"
        self.stats.framing_errors += 1
        await self.abort()
        raise LinkError(f"segment framing lost: {what}; FIFO aborted")

    async def push_records(self, words: Sequence[int], record_words: int) -> int:
        """Push whole records (``len(words)`` a multiple of ``record_words``); returns how many."""
        if len(words) % record_words:
            raise DriverError(f"{len(words)} words is not a whole number of "
                              f"{record_words}-word records")
        for i in range(0, len(words), record_words):
            await self.push_record(words[i : i + record_words])
        return len(words) // record_words

    # --- commands ----------------------------------------------------------------------------

    async def start(self) -> None:
        """Start, verify the core left Idle (or already completed a record: a very short
        program may be over before the status read), retry a lost start; then wait 2 ticks so
        the first record has loaded. Records must be queued first: the count the framing
        check uses drops by one when the first record loads (Armed → Run), which must not
        happen while a record is being framed."""
        if (await self.read("FIFO_LEVEL"))["records"] == 0:
            raise DriverError("start: queue at least one record first")
        d0 = (await self.read("SEG_DONE"))["records"]
        for _ in range(self.retries):
            await self.drv.start()
            if (await self.read("STATUS"))["state"] != 0 or \
                    (await self.read("SEG_DONE"))["records"] != d0:
                await self.drv.bus.sleep(2 / self._tick_hz())
                return
            self.stats.start_retries += 1
        raise LinkError(f"start: core still idle after {self.retries} attempts")

    async def abort(self) -> None:
        """Abort and verify: Idle and an empty FIFO (retry a lost abort)."""
        self.stats.aborts += 1
        for _ in range(self.retries):
            await self.drv.abort()
            if (await self.read("STATUS"))["state"] == 0 and \
                    (await self.read("FIFO_LEVEL"))["records"] == 0:
                return
            self.stats.abort_retries += 1
        raise LinkError(f"abort: core not idle and empty after {self.retries} attempts")

    async def check_faults(self) -> set[str]:
        """Read FAULT; raise :class:`LinkError` on a watchdog fault (the link went silent)."""
        faults = {k for k, v in (await self.read("FAULT")).items() if v}
        if "watchdog" in faults:
            raise LinkError(f"fabric watchdog expired (link silent); faults: "
                            f"{', '.join(sorted(faults))}")
        return faults
