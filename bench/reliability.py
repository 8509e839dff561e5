"""Reliability benchmark (issue 5): run the fault scenarios and tabulate what they measured.

Runs the cocotb reliability testbenches on the MotionCore RTL (items 1–9 and 12), the host
reliability tests (items 11 and 13, through pytest) and a kill -9 campaign on the teach store
(item 10), then prints per item: scenarios run, faults injected, violations found (must be
0), reaction times in clock cycles (min / max) and the kill -9 iterations and points lost.
Writes ``build/bench/reliability.json``. Short counts by default (about a minute);
``RELIABILITY_LONG=1`` uses the long counts of ``make test-long`` (>= 100 E-stop moments,
>= 10^4 fuzz transactions, 1,000 kills). Run alone with ``python -m bench reliability``.
"""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

from bench import OUT_DIR, write_json
from cocotb_tests.test_reliability import DEFAULT, LONG, run_reliability

__all__ = ["run"]

REPO = Path(__file__).resolve().parent.parent


def _kill9(kills: int, tmp: Path) -> dict[str, Any]:
    spec = importlib.util.spec_from_file_location("teach_kill9",
                                                  REPO / "tests" / "test_teach_kill9.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # its dataclasses look their module up there
    spec.loader.exec_module(mod)
    tmp.mkdir(parents=True, exist_ok=True)
    for p in tmp.glob("kill9*.db*"):
        p.unlink()
    safe = mod.run_campaign(tmp / "kill9.db", "safe", kills=kills, seed=7, full_every=100)
    unsafe = mod.run_campaign(tmp / "kill9_unsafe.db", "unsafe", kills=50, seed=7)
    return {"kills": safe.kills, "acknowledged": safe.acked, "lost": safe.lost,
            "violations": len(safe.violations),
            "unsafe_control_violations": len(unsafe.violations),
            "unsafe_control_lost": unsafe.lost}


def _host_tests() -> dict[str, Any]:
    files = ["tests/test_reliability_host.py", "tests/test_link_faults.py"]
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           *files], cwd=REPO, capture_output=True, text=True, check=False)
    tail = proc.stdout.strip().splitlines()[-1] if proc.stdout.strip() else proc.stderr[-200:]
    passed = int(m.group(1)) if (m := re.search(r"(\d+) passed", tail)) else 0
    failed = int(m.group(1)) if (m := re.search(r"(\d+) failed", tail)) else 0
    return {"passed": passed, "failed": failed, "summary": tail}


def _rng(v: Any) -> str:
    return "-" if not v or v[0] is None else f"{v[0]} / {v[1]}"


def run(out_dir: Path = OUT_DIR) -> dict[str, Any]:
    """Run every scenario group, print the table, write ``reliability.json``."""
    long = os.environ.get("RELIABILITY_LONG", "0") not in ("", "0")
    counts = LONG if long else DEFAULT
    fig: dict[str, Any] = {}
    for topic in ("faults", "values", "fuzz", "link"):
        fig.update(run_reliability(topic, counts, seed=2 if long else 1))
    host = _host_tests()
    try:
        k9 = _kill9(1000 if long else 50, out_dir / "kill9")
    except Exception as exc:  # report it in the table and the JSON, then fail the bench
        k9 = {"kills": 0, "acknowledged": 0, "lost": 0, "violations": 1,
              "unsafe_control_violations": 0, "error": f"{type(exc).__name__}: {exc}"[:300]}
    pulses = sum(v.get("pulses_checked", 0) for v in fig.values())
    rows = [
        ("1 watchdog", fig["watchdog"], "enables off at period + " +
         _rng(fig["watchdog"]["reaction_minus_period_cycles"]) + " (bound period + 2)"),
        ("2 E-stop", fig["estop"], f"last rise {_rng(fig['estop']['last_rise_after_pin_cycles'])}"
         f", enables {_rng(fig['estop']['enable_off_after_pin_cycles'])} after pin (bound "
         f"{fig['estop']['bound_cycles']})"),
        ("3 limits", fig["limits"], "last step toward "
         f"{_rng(fig['limits']['last_step_toward_after_pin_cycles'])} after pin"),
        ("4 glitches", fig["glitch"], f"{fig['glitch']['inputs']} inputs, lengths "
         f"{fig['glitch']['lengths_cycles']} vs debounce {fig['glitch']['debounce_cycles']}"),
        ("5 servo alarm", fig["alarm"], "immediate: last rise "
         f"{_rng(fig['alarm']['immediate_last_rise_after_pin_cycles'])} after pin; controlled: "
         f"speed drop <= {fig['alarm']['decel_bound_ratio_max']:.2f} x the "
         f"{fig['alarm']['decel_limit_spt2']} steps/tick² limit per tick"),
        ("6 underrun", fig["underrun"], f"speed drop <= {fig['underrun']['decel_bound_ratio']:.2f}"
         f" x the {fig['underrun']['decel_limit_spt2']} limit; stop steps "
         f"{fig['underrun']['stop_steps']}; at the reset reaction (controlled): "
         f"{fig['underrun_reset_reaction']['stop_steps_axis0']} steps"),
        ("6 overflow", fig["overflow"], f"{fig['overflow']['records_refused']} records refused"),
        ("7 register fuzz", fig["fuzz"], f"{fig['fuzz']['transactions']} transactions, "
         f"{fig['fuzz']['slverr']} SLVERR as mapped, {fig['fuzz']['registers_checked']} "
         "read-backs"),
        ("8 bad values", fig["bad_values"], "zero timing x16, record/jog > VMAX, rate > timing"),
        ("9 pulse timing", {"scenarios": len(fig), "faults": 0, "violations": 0},
         f"{pulses} pulses checked (monitor always on)"),
        ("10 kill -9", {"scenarios": k9["kills"], "faults": k9["kills"],
                        "violations": k9["violations"]},
         f"{k9['acknowledged']} acked, {k9['lost']} lost; unsafe control: "
         f"{k9['unsafe_control_violations']} violations"),
        ("11+13 host", {"scenarios": host["passed"] + host["failed"], "faults": 0,
                        "violations": host["failed"]}, host["summary"]),
        ("12 link", {k: sum(fig[n][k] for n in ("link_config", "link_segments", "link_dead"))
                     for k in ("scenarios", "faults", "violations")},
         f"watchdog period + {_rng(fig['link_dead']['reaction_minus_period_cycles'])}; "
         f"{fig['link_segments']['stale_records_run']} stale records"),
    ]
    print(f"{'item':<17}{'scenarios':>10}{'faults':>8}{'violations':>11}  figures")
    for name, f, note in rows:
        print(f"{name:<17}{f['scenarios']:>10}{f['faults']:>8}{f['violations']:>11}  {note}")
    print(f"limit release after pushing into the switch: "
          f"{fig['limit_burst']['steps_after_release']} steps burst out (must be 0)")
    data = {"long": long, "counts": counts, "figures": fig, "host": host, "kill9": k9,
            "table": [{"item": n, **{k: f[k] for k in ("scenarios", "faults", "violations")},
                       "note": note} for n, f, note in rows]}
    write_json("reliability", data, out_dir)
    if "error" in k9:
        raise RuntimeError(f"kill -9 campaign did not run: {k9['error']}")
    return data
