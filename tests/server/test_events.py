"""The event bus: sequence numbers, latest-value-wins telemetry for viewers, a recorder
that never loses an event."""

from __future__ import annotations

import asyncio

import pytest

from server.bus import EventBus, SubscriptionOverflowError
from server.events import MapChanged, ModeChanged, StateSnapshot
from tests.server.console_helpers import make_console, run


def _state() -> StateSnapshot:
    return make_console().runtime.snapshot()


def test_events_are_numbered_in_order_for_every_subscriber() -> None:
    async def main() -> None:
        bus = EventBus()
        first, second = bus.subscribe(), bus.subscribe(lossless=True)
        for mode in ("teleop", "semi_auto", "autonomous"):
            await bus.publish(ModeChanged(mode, "x", "test"))
        for subscription in (first, second):
            seqs = [(await subscription.get()).seq for _ in range(3)]
            assert seqs == [1, 2, 3]
        assert bus.seq == 3

    run(main())


def test_a_slow_viewer_gets_the_latest_state_and_no_growing_backlog() -> None:
    state = _state()

    async def main() -> None:
        bus = EventBus()
        viewer = bus.subscribe(maxsize=16)
        for _ in range(1000):
            await bus.publish(state)
        await bus.publish(ModeChanged("teleop", "semi_auto", "test"))
        assert len(viewer) == 2  # one state (the newest), then the mode change
        latest = await viewer.get()
        assert latest.seq == 1000 and latest.kind == "state"
        assert (await viewer.get()).kind == "mode_changed"
        assert viewer.dropped == 999

    run(main())


def test_map_updates_queued_for_a_viewer_merge_and_the_newest_category_wins() -> None:
    async def main() -> None:
        bus = EventBus()
        viewer = bus.subscribe()
        await bus.publish(MapChanged(((1, 1, 2), (2, 1, 6))))
        await bus.publish(MapChanged(((1, 1, 3),)))
        merged = await viewer.get()
        assert isinstance(merged.body, MapChanged)
        assert sorted(merged.body.cells) == [(1, 1, 3), (2, 1, 6)]
        assert viewer.get_nowait() is None

    run(main())


def test_a_viewer_that_cannot_keep_the_events_it_must_not_lose_is_told_so() -> None:
    async def main() -> None:
        bus = EventBus()
        viewer = bus.subscribe(maxsize=4)
        for index in range(6):
            await bus.publish(ModeChanged(str(index), "x", "test"))
        assert viewer.overflowed
        with pytest.raises(SubscriptionOverflowError, match="reconnect"):
            while True:
                await viewer.get()

    run(main())


def test_the_recorder_loses_nothing_and_the_publisher_waits_for_room() -> None:
    state = _state()

    async def main() -> list[int]:
        bus = EventBus()
        recorder = bus.subscribe(lossless=True, maxsize=8)
        got: list[int] = []

        async def slow_reader() -> None:
            while len(got) < 100:
                got.append((await recorder.get()).seq)
                await asyncio.sleep(0.001)

        reader = asyncio.create_task(slow_reader())
        for _ in range(100):
            await bus.publish(state)
            assert len(recorder) <= 8
        await reader
        return got

    assert run(main()) == list(range(1, 101))
