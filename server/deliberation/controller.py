"""The semi-autonomous controller: the robot's mind behind one robot in one scene.

``observe(frame)`` folds a ``SensorFrame`` into the belief map and the victim tracker;
``decide()`` returns the next ``Decision`` (a move, a prompt, a tag, exit) or ``None``;
``feedback(action, result)`` tells how a move ended, ``answer(prompt, response)`` the
operator's answer, ``learn_from_operator(action, result)`` the operator's own moves. What
it waits for between those calls is its ``Phase``. A ``Brain`` chooses from the
``Situation`` (``assessment``); a ``TargetPicker`` where to explore (``targeting``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from robot_bridge.types import Action, MoveResult, Pose, SensorFrame
from server.deliberation.assessment import Assessment
from server.deliberation.belief import BeliefMap
from server.deliberation.brain import Brain, default_brain
from server.deliberation.checks import check_instance
from server.deliberation.config import ControllerConfig
from server.deliberation.controller_readings import ControllerReadings
from server.deliberation.decisions import (
    ActionDecision,
    Decision,
    ExitScene,
    Mode,
    Prompt,
    PromptKind,
    PromptResponse,
    Tag,
)
from server.deliberation.errors import DeliberationError, PhaseError
from server.deliberation.exploration import ExplorationWeights
from server.deliberation.identification import Identification
from server.deliberation.maxq.hierarchy import Node, Primitive
from server.deliberation.moves import ACTION_OF, MOVES, PRIMITIVE_OF, MoveLog
from server.deliberation.phase import Phase, advance
from server.deliberation.planning import Cell, Plan
from server.deliberation.prompts import PromptDesk, prompt_kind
from server.deliberation.scoring import Scorer
from server.deliberation.situation import NavState, Situation, nav_state
from server.deliberation.slot_victim import SlotRun
from server.deliberation.targeting import DirectionPicker, ExplorationState, TargetPicker
from server.deliberation.tracker import VictimTracker
from server.deliberation.training_rules import TrainingRules
from server.deliberation.victims import estimate_victim

# Brain is named here too: the composition root has always found it beside the Controller.
__all__ = ["Brain", "Controller"]

_DEFAULT_PICKER = DirectionPicker()
_DEFAULT_CONFIG = ControllerConfig()


class Controller(ControllerReadings):
    """One robot's mind on a ``width`` × ``height`` map of ``cell_m`` cells. See the module.

    ``brain`` defaults to a greedy ``MaxQAgent`` over ``policy``'s tables (an untrained,
    all-zero one if ``policy`` is ``None``; the runtime passes the shipped policy).
    ``mode`` and ``weights`` are the operator's, changed at run time by ``set_mode`` and
    ``set_weights``. ``picker`` chooses the exploration targets (a ``DirectionPicker`` by
    default); ``config`` holds the rest of the settings (``ControllerConfig``); ``rules``
    are the lab's (``TrainingRules``: a judge, the shield off, refused early exits) — the
    console passes none. ``seed`` seeds the default brain. ``keep_takeover``: after a
    take-over the operator drives until ``hand_back`` (the console); else their first
    successful move hands back (the lab's simulated operator).
    """

    def __init__(
        self,
        width: int,
        height: int,
        *,
        cell_m: float,
        brain: Brain | None = None,
        policy: Any = None,
        mode: Mode = Mode.SEMI_AUTO,
        weights: ExplorationWeights | None = None,
        picker: TargetPicker = _DEFAULT_PICKER,
        config: ControllerConfig = _DEFAULT_CONFIG,
        rules: TrainingRules | None = None,
        seed: int = 0,
        keep_takeover: bool = False,
    ) -> None:
        check_instance("Controller", "mode", mode, Mode)
        check_instance("Controller", "config", config, ControllerConfig)
        self._mode = mode
        self.config = config
        self.picker = picker
        self.rules = rules
        self.belief = BeliefMap(width, height, cell_m=cell_m, terrain=config.terrain)
        self.victims = Identification(
            self.belief, VictimTracker(config.victims, cell_m=cell_m), config, self._emit
        )
        if config.victim_slot is not None:
            self.victims.slot = SlotRun(config.victim_slot, config.victims, seed=seed)
        self.brain: Brain = brain if brain is not None else default_brain(policy, seed)
        self.score = Scorer(self.brain, config.rewards, rules)
        self.exploration = ExplorationState(weights or ExplorationWeights())
        self._log = MoveLog(config.rewards)
        self._assessment = Assessment(
            self.belief, self.victims, picker, self.exploration, self._log, config
        )

        self.pose: Pose | None = None
        self.frame: SensorFrame | None = None
        self.plan: Plan | None = None
        """The plan being followed (towards the exploration target or the candidate)."""
        self.exit_reason = ""
        self.moves = 0
        """Moves the controller decided."""
        self.operator_moves = 0

        self._phase = Phase.READY
        self._kept_by_operator = False
        self.keep_takeover = keep_takeover
        self._takeover_resolved = False
        self._desk = PromptDesk()
        self._move: tuple[Action, NavState, Pose] | None = None
        self._demo: tuple[Primitive, NavState, float] | None = None
        self._asked = False
        self.on_event: Callable[[str, dict[str, Any]], None] | None = None
        """Optional hook the runtime may set: called with (kind, details) on tags,
        dismissals, hand-overs and target changes (no I/O here: the hook does it)."""

    @property
    def operator_driving(self) -> bool:
        """The operator accepted a take-over and drives (until ``hand_back`` or a move that
        succeeds: ``keep_takeover``); a run that ends while they drive leaves it to them."""
        return self._phase is Phase.OPERATOR_DRIVING or self._kept_by_operator

    @property
    def takeover_resolved(self) -> bool:
        """A move of the operator's take-over succeeded: they may hand back when they choose."""
        return self.operator_driving and self._takeover_resolved

    def hand_back(self) -> None:
        """The operator gives the driving back after a take-over (else a ``PhaseError``)."""
        if not self.operator_driving:
            raise PhaseError(f"hand_back: no take-over (the controller is {self._phase.value})")
        self._takeover_resolved = False
        if self._kept_by_operator:
            self._kept_by_operator = False
        else:
            self._go(Phase.READY, "hand_back")
        self._emit("control_back", {})

    def set_mode(self, mode: Mode) -> None:
        """Switch mode. A prompt an autonomous robot no longer asks is withdrawn."""
        check_instance("Controller", "mode", mode, Mode)
        self._mode = mode
        if mode is not Mode.SEMI_AUTO and self._desk.withdraw() and self._phase is Phase.ASKING:
            self._go(Phase.READY, "set_mode")
        if mode is Mode.AUTONOMOUS or (mode is Mode.TELEOP and self.keep_takeover):
            # Teleop: the operator drives anyway; back in semi_auto, the robot does.
            self._kept_by_operator = False
            self._takeover_resolved = False
            if self._phase is Phase.OPERATOR_DRIVING:
                self._go(Phase.READY, "set_mode")

    def set_weights(self, weights: ExplorationWeights) -> None:
        """The operator's w_l, w_p, w_q (validated by ``ExplorationWeights``); the target
        is chosen again with them."""
        self.exploration.reweigh(weights)

    def observe(self, frame: SensorFrame) -> list[Cell]:
        """Fold a frame into the belief and the victim tracker; the changed cells."""
        if frame.pose is None:
            raise DeliberationError(
                "the sensor frame has no grid pose: the controller needs the robot's cell "
                "(give the serial driver the start pose)"
            )
        changed = self.belief.update(frame)
        self.pose = frame.pose
        self.frame = frame
        heat = estimate_victim(frame.thermal_k, params=self.config.victims)
        self.victims.tracker.observe(self.belief, frame.pose, heat, frame.thermal_k)
        if self.victims.slot is not None:
            self.victims.slot.see(self.victims.tracker.candidates, frame.pose, frame.thermal_k)
        if self._demo is not None:
            primitive, before, reward = self._demo
            self._demo = None
            if self.brain.learning and not self.done:
                self.suggestion()
                after = nav_state(self.belief, frame.pose, self.plan, self._assessment.stuck)
                self.brain.demonstrate(primitive, before, reward, after)
        return changed

    def decide(self) -> Decision | None:
        """The next thing to do, or ``None`` (teleop, waiting for an answer or a move's
        result, operator driving, done)."""
        if self._phase is not Phase.READY or self.pose is None or self._mode is Mode.TELEOP:
            return None
        shield = self.rules.shield if self.rules is not None else True
        for _ in range(100):
            # One question at a time: after a prompt, the robot moves before it asks again.
            can_ask = self._mode is Mode.SEMI_AUTO and not self._asked
            asking = self._desk.is_open(PromptKind.DIRECTION)
            situation, self.plan = self._assessment.situation(
                self.pose, self._mode, can_ask=can_ask, direction_open=asking
            )
            node = self.brain.choose(situation, shield=shield)
            decision = self._enact(node, situation)
            if decision is not None:
                return decision
        raise RuntimeError("the controller's brain chose 100 exits in a row that were refused")

    def _enact(self, node: Node, s: Situation) -> Decision | None:
        assert self.pose is not None
        if isinstance(node, Primitive):
            if node in ACTION_OF:
                action = ACTION_OF[node]
                nav = s.nav_for(self.brain.identifying)
                self._go(Phase.MOVING, "decide")
                self._move = (action, nav, self.pose)
                self.moves += 1
                return ActionDecision(action, reason=self._reason(nav))
            if node is Primitive.TAG:
                return self._tag(by_operator=False)
            return self._exit()
        return self._ask(prompt_kind(node, adjacent=s.adjacent))  # an HC node

    def _reason(self, nav: NavState) -> str:
        what = "the possible victim" if self.brain.identifying else "exploration target"
        cand, waypoint = self.victims.candidate, self.exploration.waypoint
        cell = cand.cell if self.brain.identifying and cand else waypoint or self.target
        what = "the operator's waypoint" if cell == waypoint and waypoint else what
        return f"towards {what} {cell} (next cell {nav.direction.name.lower()})"

    def _ask(self, kind: PromptKind) -> Prompt:
        prompt = self._desk.ask(
            kind,
            candidate=self.victims.candidate,
            params=self.config.victims,
            thermal_k=None if self.frame is None else self.frame.thermal_k,
            stuck=self._log.stuck,
            utility=self.exploration.utility,
            pose=self.pose,
            park=self.config.prompt_wait == "park",
        )
        if not prompt.parked:
            self._go(Phase.ASKING, "decide")
        elif prompt.kind is PromptKind.VICTIM and prompt.cell is not None:
            self.victims.park(prompt.cell)  # set aside till the answer; the robot goes on
        self._asked = True
        self.score.give(self.config.rewards.human_cost, 0)
        self._emit("prompt", {"id": prompt.id, "kind": prompt.kind.value})
        return prompt

    def _tag(self, *, by_operator: bool, cell: Cell | None = None) -> Tag:
        cand = self.victims.candidate
        if cell is None:
            assert cand is not None
            cell = cand.cell
        p = 1.0 if by_operator else (cand.adjacent_p or cand.p if cand else 1.0)
        tag, new = self.victims.tag(cell, p, by_operator=by_operator)
        self.score.tag(cell, new=new, by_operator=by_operator)
        self.victims.candidate = None
        self._emit("tag", {"cell": cell, "p": p, "by_operator": by_operator})
        return tag

    def _exit(self) -> ExitScene | None:
        pose = self.pose
        assert pose is not None
        explored = self.score.exit(
            self.belief, self.tagged, lambda: self._assessment.plan_explore(pose, commit=False)
        )
        if explored is None:
            return None  # training refused it
        self.brain.end_episode()
        self._go(Phase.DONE, "decide")
        self.exit_reason = (
            "nothing left to explore" if explored else "exited with unexplored cells left"
        )
        self._emit("exit", {"explored": explored})
        return ExitScene(self.exit_reason)

    def end(self) -> None:
        """The run ended without an exit (time limit, a fall): close the brain's episode."""
        if not self.done:
            self._kept_by_operator = self._phase is Phase.OPERATOR_DRIVING
            self.brain.end_episode()
            self._go(Phase.DONE, "end")

    def feedback(self, action: Action, result: MoveResult) -> None:
        """How the robot's last ``ActionDecision`` ended."""
        if self._phase is not Phase.MOVING or self._move is None:
            raise PhaseError(
                f"feedback({action}, {result}) without a move decided "
                f"(the controller is {self._phase.value})"
            )
        decided, nav, before = self._move
        if action is not decided:
            raise PhaseError(f"feedback for {action} but the controller decided {decided}")
        self._move = None
        self._go(Phase.READY, "feedback")
        self._asked = False
        self.score.give(self._log.record(self.belief, action, result, nav, before), 1)
        if result is MoveResult.FELL:
            self.end()

    def learn_from_operator(self, action: Action, result: MoveResult) -> None:
        """An operator's move (teleop, or driving after a take-over): the map learns what it
        did, Navigate learns from it, and a take-over ends when a move succeeds."""
        if action is Action.STOP or self.pose is None:
            return
        before = self.pose
        nav = nav_state(self.belief, before, self.plan, self._assessment.stuck)
        self._asked = False
        reward = self._log.record(self.belief, action, result, nav, before)
        self.operator_moves += 1
        # Navigate learns from the move once the next frame shows where it led (observe).
        self._demo = (PRIMITIVE_OF[action], nav, reward)
        if self.operator_driving:
            self.score.give(reward + self.config.rewards.operator_step, 1)
            if action in MOVES and result is MoveResult.DONE:
                # Succeeded: back to us (keep_takeover: when the operator hands back).
                if self.keep_takeover:
                    self._takeover_resolved = True
                else:
                    self.hand_back()
        if result is MoveResult.FELL:
            self.end()

    def answer(self, prompt_id: int, response: PromptResponse | str) -> None:
        """The operator's answer to the open prompt ``prompt_id``: an ``AnswerError``
        (``UnknownPromptError``, ``PromptClosedError``, ``InvalidAnswerError``) says why it
        is refused; nothing changed then."""
        if self.done and self._desk.open_prompt is not None:
            raise PhaseError(f"answer to prompt {prompt_id}: the run is over")
        prompt, response = self._desk.take_answer(prompt_id, response)
        taken = response is PromptResponse.TAKE_CONTROL
        if not prompt.parked and not taken:
            self._go(Phase.READY, "answer")  # a parked one: the robot went on without it
        if prompt.kind is PromptKind.VICTIM:
            assert prompt.cell is not None
            if response is PromptResponse.TAG:
                self._tag(by_operator=True, cell=prompt.cell)
            else:
                self.victims.reject(prompt.cell)
        elif prompt.kind is PromptKind.DIRECTION:
            self.exploration.operator_direction = response.heading
            self.exploration.target = None
        elif taken:
            self._go(Phase.OPERATOR_DRIVING, "answer")
            self._emit("takeover", {})
        else:
            self._log.stuck = 0  # the operator says: try again yourself

    def suggestion(self) -> Action | None:
        """The robot's next planned step from where it stands now (for an operator who
        drives after a take-over): towards the candidate, else the exploration target."""
        if self.pose is None or self.done:
            return None
        self.plan = self._assessment.suggestion(self.pose, self._mode)
        return None if self.plan is None else self.plan.action

    def operator_tag(self) -> Tag | None:
        """The operator tags the cell ahead (teleop); ``None``: tagged already, or off the map."""
        return None if self.pose is None else self.victims.operator_tag(self.pose)

    def _emit(self, kind: str, details: dict[str, Any]) -> None:
        if self.on_event is not None:
            self.on_event(kind, details)

    def _go(self, phase: Phase, call: str) -> None:
        self._phase = advance(self._phase, phase, call=call)
