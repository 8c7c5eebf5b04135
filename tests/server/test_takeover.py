"""Who drives, on the server: a take-over lasts until the operator hands back (the real
controller and the runtime), the one driving state every tab shows, refusals in plain
words, and clients named as people read them."""

from __future__ import annotations

import asyncio
from collections.abc import Callable

import pytest

from robot_bridge.types import Action, MapSpec, MoveResult, Pose
from server.app import App
from server.control import Role
from server.deliberation.controller import Controller
from server.deliberation.decisions import ActionDecision, Mode, Prompt, PromptKind, PromptResponse
from server.deliberation.errors import PhaseError
from server.deliberation.exploration import ExplorationWeights
from server.deliberation.phase import Phase
from server.driving import DrivingState, driving_state
from server.errors import CommandError, ConsoleError, ControlError, NotPermittedError
from server.events import Event, HandedBack
from server.runtime.types import RuntimeConfig
from server.trial import TrialState
from sim.geometry import Heading
from tests.server.console_helpers import make_console, run, settings
from tests.server.deliberation.test_controller import STUCK, asking, small_scene

PROTOCOL_WORDS = ("take_control", "set_mode", "reset_estop", "release_control", "start_trial")


# -- the controller ----------------------------------------------------------------------------
def test_the_consoles_controller_keeps_a_takeover_until_hand_back() -> None:
    controller, prompt = asking(small_scene(STUCK))
    controller.keep_takeover = True
    controller.answer(prompt.id, PromptResponse.TAKE_CONTROL)
    assert controller.operator_driving and not controller.takeover_resolved
    controller.learn_from_operator(Action.ROTATE_LEFT, MoveResult.DONE)
    controller.learn_from_operator(Action.FORWARD, MoveResult.DONE)
    # Moves that went through leave the driving with the operator; the robot decides nothing.
    assert controller.phase is Phase.OPERATOR_DRIVING and controller.operator_driving
    assert controller.takeover_resolved and controller.decide() is None
    controller.hand_back()
    assert controller.phase is Phase.READY and not controller.operator_driving
    assert not controller.takeover_resolved
    assert controller.decide() is not None  # the robot goes on from where it stands
    with pytest.raises(PhaseError, match="hand_back: no take-over"):
        controller.hand_back()


def test_without_keep_takeover_the_first_move_that_goes_through_hands_back() -> None:
    controller, prompt = asking(small_scene(STUCK))
    assert controller.keep_takeover is False  # the lab's operators: as before
    controller.answer(prompt.id, PromptResponse.TAKE_CONTROL)
    controller.learn_from_operator(Action.FORWARD, MoveResult.DONE)
    assert not controller.operator_driving and controller.phase is Phase.READY


def test_a_switch_to_teleop_ends_a_kept_takeover_so_semi_auto_is_the_robots_again() -> None:
    controller, prompt = asking(small_scene(STUCK))
    controller.keep_takeover = True
    controller.answer(prompt.id, PromptResponse.TAKE_CONTROL)
    controller.set_mode(Mode.TELEOP)
    controller.set_mode(Mode.SEMI_AUTO)
    assert not controller.operator_driving and controller.phase is Phase.READY


def test_the_apps_controller_keeps_a_takeover_unless_the_setting_says_not() -> None:
    spec = MapSpec(8, 8, 0.9, Pose(1, 1, Heading.E))
    for keep in (True, False):
        app = App(
            settings(brain="frontier", takeover_until_hand_back=keep), None, None, None, None, 0
        )
        made = app.controller(spec, Mode.SEMI_AUTO, ExplorationWeights())
        assert isinstance(made, Controller) and made.keep_takeover is keep


# -- the runtime -------------------------------------------------------------------------------
TAKEOVER = Prompt(1, PromptKind.TAKEOVER, "stuck twice on rubble")


async def until(what: str, check: Callable[[], object], turns: int = 500) -> None:
    """Let the runtime's loop turn until ``check()`` holds (at most ``turns`` short waits)."""
    for _ in range(turns):
        if check():
            return
        await asyncio.sleep(0.01)
    raise AssertionError(f"{what}: never")


def test_an_accepted_takeover_lasts_until_the_operator_hands_back() -> None:
    console = make_console(
        mode=Mode.SEMI_AUTO,
        script=[TAKEOVER, ActionDecision(Action.ROTATE_LEFT)],
        config=RuntimeConfig(into_obstacle="allow"),  # the course's wall is the point here
    )
    events: list[Event] = []

    async def main() -> None:
        runtime = console.runtime
        await runtime.start()
        subscription = runtime.subscribe(maxsize=4096)
        operator = runtime.connect(None, Role.OPERATOR, keepalive=False)
        await until("the take-over prompt", lambda: runtime.open_prompt is not None)
        assert runtime.snapshot().driving is DrivingState.ROBOT
        await runtime.commands.take_control(operator)
        await runtime.commands.answer(operator, 1, PromptResponse.TAKE_CONTROL)
        assert runtime.snapshot().driving is DrivingState.OPERATOR
        for step, action in enumerate((Action.FORWARD, Action.ROTATE_LEFT, Action.FORWARD)):
            await runtime.commands.teleop(operator, action, step)
            await until("the step", lambda n=step: runtime.state.last_command_id == n)
            snapshot = runtime.snapshot()
            assert snapshot.operator_driving and snapshot.driving is DrivingState.OPERATOR
            assert snapshot.takeover_resolved and snapshot.holder == "Operator"
        assert console.controller.feedbacks == []  # the robot moved not once by itself
        await runtime.commands.hand_back(operator)
        await until("the robot's own move", lambda: console.controller.feedbacks)
        snapshot = runtime.snapshot()
        assert not snapshot.operator_driving and snapshot.driving is DrivingState.ROBOT
        with pytest.raises(CommandError, match="the robot drives itself") as refused:
            await runtime.commands.teleop(operator, Action.BACKWARD, 9)
        assert refused.value.code == "not_driving_mode"
        while (event := subscription.get_nowait()) is not None:
            events.append(event)
        await runtime.close()

    run(main())
    handed = [e.body for e in events if isinstance(e.body, HandedBack)]
    assert handed == [HandedBack("Operator", True)]


def test_an_experimenter_who_accepts_a_takeover_holds_control() -> None:
    console = make_console(mode=Mode.SEMI_AUTO, script=[TAKEOVER])

    async def main() -> None:
        runtime = console.runtime
        await runtime.start()
        boss = runtime.connect(None, Role.EXPERIMENTER, keepalive=False)
        await until("the take-over prompt", lambda: runtime.open_prompt is not None)
        await runtime.commands.answer(boss, 1, PromptResponse.TAKE_CONTROL)
        assert runtime.control.holder is boss
        assert runtime.snapshot().driving is DrivingState.OPERATOR
        await runtime.close()

    run(main())


def test_released_during_a_takeover_nobody_drives_until_someone_takes_control() -> None:
    console = make_console(
        mode=Mode.SEMI_AUTO, script=[TAKEOVER, ActionDecision(Action.ROTATE_LEFT)]
    )

    async def main() -> None:
        runtime = console.runtime
        await runtime.start()
        first = runtime.connect(None, Role.OPERATOR, keepalive=False)
        second = runtime.connect(None, Role.OPERATOR, keepalive=False)
        await until("the take-over prompt", lambda: runtime.open_prompt is not None)
        await runtime.commands.take_control(first)
        await runtime.commands.answer(first, 1, PromptResponse.TAKE_CONTROL)
        await runtime.commands.release_control(first)
        assert runtime.snapshot().driving is DrivingState.NOBODY
        for _ in range(20):  # the robot does not take the driving back by itself
            await asyncio.sleep(0.01)
        assert console.controller.feedbacks == [] and console.controller.operator_driving
        with pytest.raises(ControlError, match="nobody holds it: press Take control first"):
            await runtime.commands.hand_back(second)
        await runtime.commands.take_control(second)
        assert runtime.snapshot().driving is DrivingState.OPERATOR
        await runtime.commands.hand_back(second)
        await until("the robot's own move", lambda: console.controller.feedbacks)
        await runtime.close()

    run(main())


def test_hand_back_refusals_say_why() -> None:
    console = make_console(mode=Mode.TELEOP)

    async def main() -> None:
        runtime = console.runtime
        await runtime.start()
        operator = runtime.connect(None, Role.OPERATOR, keepalive=False)
        observer = runtime.connect(None, Role.OBSERVER, keepalive=False)
        await runtime.commands.take_control(operator)
        with pytest.raises(CommandError, match="in teleop mode the operator always drives"):
            await runtime.commands.hand_back(operator)
        await runtime.commands.set_mode(operator, Mode.SEMI_AUTO)
        with pytest.raises(CommandError, match="the robot drives already") as refused:
            await runtime.commands.hand_back(operator)
        assert refused.value.code == "no_takeover"
        with pytest.raises(NotPermittedError, match="observer"):
            await runtime.commands.hand_back(observer)
        await runtime.close()

    run(main())


def test_every_refused_key_says_why_in_plain_words() -> None:
    console = make_console(mode=Mode.SEMI_AUTO, autostart=False)
    seen: list[str] = []

    async def refused(make: Callable[[], object], words: str) -> None:
        with pytest.raises(ConsoleError, match=words) as error:
            await make()  # type: ignore[misc]
        seen.append(str(error.value))

    async def main() -> None:
        runtime = console.runtime
        await runtime.start()
        operator = runtime.connect(None, Role.OPERATOR, keepalive=False)
        observer = runtime.connect(None, Role.OBSERVER, keepalive=False)
        key = lambda who=operator: runtime.commands.teleop(who, Action.BACKWARD)  # noqa: E731
        assert runtime.snapshot().driving is DrivingState.WAITING_FOR_START
        await refused(key, "moving back refused: the trial has not started yet; press Start")
        await runtime.trials.start(operator)
        await refused(key, r"the robot drives itself \(semi-autonomous mode\); to drive, "
                      "switch the mode to teleop or accept a take-over prompt")  # fmt: skip
        await refused(lambda: key(observer), "observer")
        await runtime.commands.take_control(operator)
        await runtime.commands.set_mode(operator, Mode.TELEOP)
        await runtime.commands.release_control(operator)
        assert runtime.snapshot().driving is DrivingState.NOBODY
        await refused(key, "moving back needs driving control: nobody holds it: press Take")
        await runtime.commands.engage_estop(observer)
        snapshot = runtime.snapshot()
        assert snapshot.driving is DrivingState.ESTOPPED and snapshot.estop_by == "Observer"
        await refused(key, r"the e-stop is latched \(set by Observer\).*presses Reset e-stop")
        await runtime.commands.reset_estop(operator)
        assert runtime.snapshot().estop_by is None
        await runtime.close()

    run(main())
    assert len(seen) == 5
    for text in seen:
        assert not any(word in text for word in PROTOCOL_WORDS), text


def test_the_driving_state_puts_the_estop_first_and_the_trial_before_who_drives() -> None:
    def state(**given: object) -> DrivingState:
        facts: dict[str, object] = {
            "estop": False, "trial": TrialState.RUNNING, "mode": Mode.SEMI_AUTO,
            "takeover": False, "holder": None,
        }  # fmt: skip
        facts.update(given)
        return driving_state(**facts)  # type: ignore[arg-type]

    assert state() is DrivingState.ROBOT
    assert state(mode=Mode.AUTONOMOUS, holder="Operator") is DrivingState.ROBOT
    assert state(takeover=True, holder="Operator") is DrivingState.OPERATOR
    assert state(takeover=True) is DrivingState.NOBODY
    assert state(mode=Mode.TELEOP) is DrivingState.NOBODY
    assert state(mode=Mode.TELEOP, holder="Ann") is DrivingState.OPERATOR
    assert state(trial=TrialState.WAITING_FOR_START, mode=Mode.TELEOP, holder="Ann") is (
        DrivingState.WAITING_FOR_START
    )
    assert state(trial=TrialState.ENDED) is DrivingState.TRIAL_ENDED
    assert state(done=True) is DrivingState.TRIAL_ENDED
    assert state(estop=True, trial=TrialState.WAITING_FOR_START) is DrivingState.ESTOPPED


def test_clients_are_named_as_people_read_them_and_unique_among_the_connected() -> None:
    console = make_console()

    async def main() -> None:
        runtime = console.runtime
        first = runtime.connect(None, Role.OPERATOR)
        second = runtime.connect(None, Role.OPERATOR)
        watcher = runtime.connect(None, Role.OBSERVER)
        boss = runtime.connect(None, Role.EXPERIMENTER)
        assert [c.label for c in (first, second, watcher, boss)] == [
            "Operator", "Operator 2", "Observer", "Experimenter",
        ]  # fmt: skip
        assert runtime.rename(first, "Ann") == "Ann"
        assert runtime.rename(second, "Ann") == "Ann 2"
        assert runtime.connect("Ann", Role.OBSERVER).label == "Ann 3"
        await runtime.disconnect(first)
        assert runtime.connect(None, Role.OPERATOR).label == "Operator"

    run(main())


def test_the_apps_controller_calls_victims_with_the_learned_table_when_set() -> None:
    from server.deliberation.slot_victim import LearnedSlot

    spec = MapSpec(8, 8, 0.9, Pose(1, 1, Heading.E))
    for call, learned in (("paper", False), ("learned", True)):
        app = App(settings(brain="frontier", victim_call=call), None, None, None, None, 0)
        made = app.controller(spec, Mode.SEMI_AUTO, ExplorationWeights())
        assert isinstance(made, Controller)
        slot = made.config.victim_slot
        assert (
            isinstance(slot, LearnedSlot) is learned and (made.victims.slot is None) is not learned
        )
