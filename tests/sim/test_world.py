"""The simulated world: moves, turns and every outcome, counted."""

from __future__ import annotations

import pytest

import sim
from sim import CellKind, Heading, Move, Outcome, Pose, World, WorldError


def scene(rows: str, start: str = "1 1 N") -> sim.Scene:
    return sim.parse_scene(f"# scene: w\n# start: {start}\n{rows}")


def test_forward_backward_and_turns_move_the_robot():
    world = World(scene("...\n...\n...\n", "1 1 N"))
    assert world.step(Move.FORWARD).pose == Pose(1, 0, Heading.N)
    assert world.step(Move.BACKWARD).pose == Pose(1, 1, Heading.N)
    assert world.step(Move.ROTATE_RIGHT).pose.heading is Heading.E
    assert world.step(Move.ROTATE_LEFT).pose.heading is Heading.N
    world.step(Move.ROTATE_LEFT)
    assert world.step(Move.FORWARD).pose == Pose(0, 1, Heading.W)
    assert world.steps == 6
    assert world.visits[1, 1] == 2 and world.visits[0, 1] == 1 and world.visits[1, 0] == 1


@pytest.mark.parametrize("char", ["#", "V", "v", "R", "H"])
def test_collisions_leave_the_robot_in_place_and_are_counted_by_kind(char: str):
    world = World(scene(f".{char}.\n...\n", "1 1 N"))
    result = world.step(Move.FORWARD)
    assert result.outcome is Outcome.COLLIDED
    assert result.pose == Pose(1, 1, Heading.N)
    assert result.hit is CellKind.from_char(char)
    assert world.collisions[CellKind.from_char(char)] == 1


def test_the_grid_edge_is_a_wall():
    world = World(scene("...\n", "1 0 N"))
    result = world.step(Move.FORWARD)
    assert result.outcome is Outcome.COLLIDED and result.hit is CellKind.RUBBLE


def test_backing_into_a_victim_is_a_collision():
    world = World(scene("...\n...\n.V.\n", "1 1 N"))
    assert world.step(Move.BACKWARD).outcome is Outcome.COLLIDED
    assert world.collisions[CellKind.VICTIM] == 1


def test_falling_is_final():
    world = World(scene(".D.\n...\n", "1 1 N"))
    assert world.step(Move.FORWARD).outcome is Outcome.FELL
    assert world.fallen and world.pose == Pose(1, 0, Heading.N)
    assert world.step(Move.BACKWARD).outcome is Outcome.FELL
    assert world.pose == Pose(1, 0, Heading.N)


def test_climbable_rubble_slips_at_the_set_rate_and_is_seeded():
    def slips(seed: int, p: float = 0.15, n: int = 4000) -> int:
        world = World(scene(".c.\n...\n", "1 1 N"), seed=seed, stuck_probability=p)
        count = 0
        for _ in range(n):
            result = world.step(Move.FORWARD)
            if result.outcome is Outcome.STUCK:
                count += 1
                assert result.pose == Pose(1, 1, Heading.N)
            else:
                assert result.outcome is Outcome.DONE
                world.step(Move.BACKWARD)
        return count

    assert 0.12 * 4000 < slips(1) < 0.18 * 4000
    assert slips(2) == slips(2)
    assert slips(3, p=0.0) == 0


def test_reset_restores_the_start_and_clears_counts():
    world = World(scene(".#.\n...\n", "1 1 N"), seed=0)
    world.step(Move.FORWARD)
    world.step(Move.ROTATE_LEFT)
    assert world.reset() == Pose(1, 1, Heading.N)
    assert world.steps == 0 and world.collision_count == 0 and world.visits.sum() == 1


def test_bad_requests_say_what_is_wrong():
    s = scene("...\n...\n")
    with pytest.raises(WorldError, match=r"starts 0\.\.0, not 3"):
        World(s, 3)
    with pytest.raises(WorldError, match="between 0 and 1"):
        World(s, stuck_probability=1.5)
    with pytest.raises(WorldError, match="unknown move 9"):
        World(s).step(9)  # type: ignore[arg-type]
