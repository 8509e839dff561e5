"""The work-cycle supervisor's states, events and transition table, as data.

:class:`State` (the value says what the state waits for), :class:`Event` (what ends a wait) and
:data:`TRANSITIONS` ((state, event) -> next state, the whole machine). The diagram and the
machine that runs the table are in :mod:`sw.supervisor`, which re-exports every name here.
"""

from __future__ import annotations

from collections.abc import Mapping
from enum import Enum
from types import MappingProxyType

__all__ = [
    "TRANSITIONS",
    "Event",
    "State",
]


class State(Enum):
    """Supervisor states; the value is what the state waits for."""

    Idle = "the operator's start"
    Home = "the move to the safe home point"
    WaitMaterial = "the material sensor (or a cycle stop request)"
    LowerZ = "z down to the pick point"
    CloseGripper = "the gripper to report closed"
    Lift = "z up to the lift point above the pick station"
    Move = "the planned move to above the place point"
    Lower = "z down to the place point"
    OpenGripper = "the gripper to report open"
    Return = "the retreat above the place point and the move back above the pick station"
    Fault = "the operator's reset, refused while a fault is active"


class Event(Enum):
    """What ends a state's wait."""

    START = "operator start"
    HOMED = "at home"
    MATERIAL = "material detected"
    CYCLE_STOP = "cycle stop requested"
    DONE = "no more boxes"
    AT_PICK = "at pick point"
    CLOSED = "gripper closed"
    LIFTED = "lifted"
    ABOVE_PLACE = "above place point"
    AT_PLACE = "at place point"
    OPENED = "gripper open"
    RETURNED = "back above pick"
    FAULT = "fault"
    RESET = "operator reset"


_S, _E = State, Event
TRANSITIONS: Mapping[tuple[State, Event], State] = MappingProxyType({
    (_S.Idle, _E.START): _S.Home,
    (_S.Home, _E.HOMED): _S.WaitMaterial,
    (_S.WaitMaterial, _E.MATERIAL): _S.LowerZ,
    (_S.WaitMaterial, _E.CYCLE_STOP): _S.Idle,
    (_S.WaitMaterial, _E.DONE): _S.Idle,
    (_S.LowerZ, _E.AT_PICK): _S.CloseGripper,
    (_S.CloseGripper, _E.CLOSED): _S.Lift,
    (_S.Lift, _E.LIFTED): _S.Move,
    (_S.Move, _E.ABOVE_PLACE): _S.Lower,
    (_S.Lower, _E.AT_PLACE): _S.OpenGripper,
    (_S.OpenGripper, _E.OPENED): _S.Return,
    (_S.Return, _E.RETURNED): _S.WaitMaterial,
    (_S.Fault, _E.RESET): _S.Idle,
    # A fault ends the wait of every state but Fault itself (there, reset is refused while any
    # fault is active).
    **{(s, _E.FAULT): _S.Fault for s in State if s is not _S.Fault},
})
"""The whole transition table: (state, event) -> next state."""
