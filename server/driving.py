"""Who drives the robot now: one explicit state, the same for every viewer.

The console shows it as a coloured banner over the 3-D view in every tab, and the state
message carries it (``driving``), so no page has to guess it from the mode, the control
holder, the take-over and the e-stop. In the order they win:

- ``estopped``: the e-stop is latched; nothing moves until it is reset;
- ``waiting_for_start``: the trial has not started; the robot senses but does not move;
- ``trial_ended``: the trial is over; the robot stands until a new trial;
- ``operator``: an operator drives (teleop mode, or after accepting a take-over): the
  control holder's keys move the robot, nobody else's do;
- ``nobody``: it is an operator's turn to drive, but nobody holds control (press Take
  control; or, after a take-over, hand back to the robot);
- ``robot``: the robot drives itself (semi_auto or autonomous).

Pure: a function of the facts it is given.
"""

from __future__ import annotations

import enum

from server.deliberation.decisions import Mode
from server.trial import TrialState

__all__ = ["DrivingState", "driving_state"]


class DrivingState(enum.Enum):
    """Who drives the robot now (see the module's docstring)."""

    ESTOPPED = "estopped"
    WAITING_FOR_START = "waiting_for_start"
    TRIAL_ENDED = "trial_ended"
    OPERATOR = "operator"
    NOBODY = "nobody"
    ROBOT = "robot"


def driving_state(
    *,
    estop: bool,
    trial: TrialState | None,
    mode: Mode,
    takeover: bool,
    holder: str | None,
    done: bool = False,
) -> DrivingState:
    """The driving state of a console whose e-stop is ``estop``, trial ``trial``, mode
    ``mode``, with an accepted take-over (``takeover``) and control ``holder``."""
    if estop:
        return DrivingState.ESTOPPED
    if trial is TrialState.WAITING_FOR_START:
        return DrivingState.WAITING_FOR_START
    if trial is TrialState.ENDED or done:
        return DrivingState.TRIAL_ENDED
    if mode is Mode.TELEOP or takeover:
        return DrivingState.OPERATOR if holder is not None else DrivingState.NOBODY
    return DrivingState.ROBOT
