"""What the console, the runtime and the lab read of a ``Controller``: its phase and mode,
the operator's weights, the open prompts, the exploration target and utilities, the tags,
the prompts asked and the reward so far. Reading never changes the controller."""

from __future__ import annotations

from server.deliberation.decisions import Mode, Prompt, Tag
from server.deliberation.exploration import ExplorationUtility, ExplorationWeights
from server.deliberation.identification import Identification
from server.deliberation.phase import Phase
from server.deliberation.planning import Cell
from server.deliberation.prompts import PromptDesk
from server.deliberation.scoring import Scorer
from server.deliberation.targeting import ExplorationState

__all__ = ["ControllerReadings"]


class ControllerReadings:
    """The read side of ``Controller`` (its base): properties over the state it keeps."""

    _phase: Phase
    _mode: Mode
    _desk: PromptDesk
    exploration: ExplorationState
    score: Scorer
    victims: Identification

    @property
    def phase(self) -> Phase:
        """What the controller waits for (``Phase``)."""
        return self._phase

    @property
    def done(self) -> bool:
        """The run is over: the robot exited or fell, or ``end`` was called."""
        return self._phase is Phase.DONE

    @property
    def mode(self) -> Mode:
        """Teleop, semi-autonomous or autonomous."""
        return self._mode

    @property
    def weights(self) -> ExplorationWeights:
        """The operator's exploration weights w_l, w_p, w_q."""
        return self.exploration.weights

    @property
    def pending_prompt(self) -> Prompt | None:
        """The oldest prompt waiting for the operator's answer, if any."""
        return self._desk.open_prompt

    @property
    def open_prompts(self) -> tuple[Prompt, ...]:
        """Every prompt waiting for its answer, oldest first (parked ones too)."""
        return self._desk.open_prompts

    @property
    def utility(self) -> ExplorationUtility | None:
        """The region utilities (eq. 7) of the last target choice, if it computed them."""
        return self.exploration.utility

    @property
    def target(self) -> Cell | None:
        """The exploration target cell."""
        return self.exploration.target

    @property
    def hc_requests(self) -> int:
        """The prompts asked (HC requests)."""
        return self._desk.asked

    @property
    def total_reward(self) -> float:
        """What the run earned so far."""
        return self.score.total

    @property
    def tagged(self) -> list[Tag]:
        """The victims tagged, by the robot or the operator, in order."""
        return self.victims.tagged

    def goal(self) -> Cell | None:
        """The cell the robot is heading for: the candidate it approaches, else its
        exploration target (what an operator who takes over drives towards)."""
        cand = self.victims.candidate
        return cand.cell if cand is not None else self.target
