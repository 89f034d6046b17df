"""Staying out of trouble: :feel-force, :runaway, escape averaging, obstacle memory, wandering."""

from __future__ import annotations

from coop_actors.behaviours import Memory, Task, decide
from coop_actors.behaviours.motion import average, obstacle_point, wander_direction
from protocol.messages import Chirp


def test_the_escape_heading_is_the_circular_mean_of_escape_and_purpose():
    assert average(90, 1, 0, 5) == (45, 3)
    assert average(350, 1, 10, 5) == (0, 3)  # the mean wraps through 0, not through 180


def test_exactly_opposite_escape_and_purpose_turn_left_of_purpose():
    assert average(180, 1, 0, 5) == (90, 3)
    assert average(90, 1, 270, 5) == (0, 3)


def test_an_idle_creature_runs_away_at_caution_speed(kit):
    p = kit.persona()
    out, _ = decide(kit.obs(1, proximity=kit.ping(30)), [], ["R1"], Memory(), p, 4000)
    assert (out.heading, out.speed, out.plan) == (210, 1, "runaway")


def test_an_idle_creature_with_nothing_near_stays_still(kit):
    out, _ = decide(kit.obs(1), [], ["R1"], Memory(), kit.persona(), 4000)
    assert (out.speed, out.plan) == (0, "idle")


def test_a_creature_with_a_purpose_angles_back_on_track_when_something_is_near(kit):
    task = Task(kind="move", started=0, old=(0, 0), target=(100, 0), goal=(100, 0), phase="out")
    mem = Memory(task=task)
    out, _ = decide(kit.obs(1, proximity=kit.ping(90)), [], ["R1"], mem, kit.persona(), 4000)
    # Escape is 270, purpose is 0: the circular mean is 315, the speed the mean of 1 and 5.
    assert (out.heading, out.speed) == (315, 3)


def test_a_sensed_obstacle_is_noted_as_unknown_with_its_estimated_point(kit):
    _, mem = decide(kit.obs(1, x=10, y=20, proximity=kit.ping(90, 15)), [], ["R1"], Memory(), kit.persona(), 4000)
    note = mem.notes[-1]
    assert (note.token, note.x, note.y, note.ox, note.oy) == ("UNKNOWN", 10, 20, 10, 35)
    assert obstacle_point((0, 0), kit.ping(180, 7)) == (-7, 0)


def test_obstacle_memory_is_forgotten_after_every_twelve_sensings(kit):
    p = kit.persona()
    mem = Memory()
    sizes = []
    for t in range(25):
        _, mem = decide(kit.obs(t, proximity=kit.ping(t * 7 % 360)), [], ["R1"], mem, p, 4000)
        sizes.append(len(mem.notes))
    assert sizes[:12] == list(range(1, 13))
    assert sizes[12] == 1 and sizes[23] == 12 and sizes[24] == 1
    assert mem.sensings == 25


def test_a_sleeping_creature_still_stays_out_of_trouble(kit):
    out, _ = decide(kit.obs(1, proximity=kit.ping(0)), [], ["R1"], Memory(asleep=True), kit.persona(), 4000)
    assert (out.heading, out.speed) == (180, 1)


def test_a_beacon_moves_away_at_caution_speed_from_anything_next_to_it(kit):
    p = kit.persona("B1", kind="beacon")
    out, _ = decide(kit.obs(1, proximity=kit.ping(0)), [], ["B1"], Memory(), p, 4000)
    assert (out.heading, out.speed, out.plan) == (180, 1, "runaway")


def test_a_beacon_with_nothing_near_stays_put(kit):
    out, _ = decide(kit.obs(1), [], ["B1"], Memory(), kit.persona("B1", kind="beacon"), 4000)
    assert (out.heading, out.speed, out.plan) == (None, 0, "idle")


def test_a_wanderer_chirps_every_ten_ticks_and_changes_direction_every_twenty_five(kit):
    p = kit.persona("W1", kind="wanderer")
    mem = Memory()
    chirps, headings = [], []
    for t in range(60):
        out, mem = decide(kit.obs(t, x=t, y=-t), [], ["W1"], mem, p, 4000)
        chirps += [(m.tick, m.x, m.y) for m in out.rf if isinstance(m, Chirp)]
        headings.append(out.heading)
        assert out.speed == 5 and out.plan == "wander"
    assert chirps == [(t, t, -t) for t in range(0, 60, 10)]
    assert len(set(headings[0:25])) == 1 and len(set(headings[25:50])) == 1
    assert headings[0] == wander_direction(p, 0) and headings[25] == wander_direction(p, 25)


def test_wandering_is_reproducible_from_the_seed_and_differs_between_seeds(kit):
    a, b = kit.persona("W1", kind="wanderer"), kit.persona("W1", kind="wanderer", seed=8)
    assert [wander_direction(a, t) for t in range(0, 500, 25)] == [wander_direction(a, t) for t in range(0, 500, 25)]
    assert [wander_direction(a, t) for t in range(0, 500, 25)] != [wander_direction(b, t) for t in range(0, 500, 25)]


def test_a_wanderer_chirps_at_its_scenarios_period_and_a_silent_one_never(kit):
    for every, expected in ((3, list(range(0, 12, 3))), (0, [])):
        p, mem = kit.persona("W1", kind="wanderer", chirp_every=every), Memory()
        ticks = []
        for t in range(12):
            out, mem = decide(kit.obs(t), [], ["W1"], mem, p, 4000)
            ticks += [m.tick for m in out.rf if isinstance(m, Chirp)]
        assert ticks == expected
