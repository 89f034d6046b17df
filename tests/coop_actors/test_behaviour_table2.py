"""Table 2, row by row, and the getting-stuck rules of :move-to."""

from __future__ import annotations

from coop_actors.behaviours import Mark, Memory, Rescue, Task, decide
from protocol.messages import ArmCommand, HelpDone, HelpRequest, LocateRequest, MsgId, TowPing

HOME = (0, 0)
CYL = (100, 0)


def _task(**kw):
    fields = {"kind": "retrieve", "started": 0, "old": HOME, "object": "Cyl1", "target": CYL}
    fields.update(kw)
    return Task(**fields)


def _kinds(out):
    return [e.kind for e in out.events]


def test_a_grasping_creature_within_retrieve_speed_of_home_is_done(kit):
    mem = Memory(task=_task(target=HOME, grasped=True))
    out, mem = decide(kit.obs(50, x=3, y=1, holding="Cyl1"), [], ["R1"], mem, kit.persona(), 4000)
    assert out.plan == "done"
    assert out.arm == ArmCommand(extend=False, release=True)
    assert "task_done" in _kinds(out) and mem.task is None


def test_a_grasping_creature_whose_target_is_home_heads_home(kit):
    mem = Memory(task=_task(target=HOME, grasped=True))
    out, mem = decide(kit.obs(50, x=60, y=0, holding="Cyl1"), [], ["R1"], mem, kit.persona(), 4000)
    assert (out.plan, out.heading, out.speed) == ("heading-home", 180, 5)
    assert out.arm is None  # any arm command that does not extend would let go of the tow


def test_a_creature_that_just_grasped_turns_for_home(kit):
    mem = Memory(task=_task(grasp_tick=49))
    out, mem = decide(kit.obs(50, x=85, y=0, holding="Cyl1"), [], ["R1"], mem, kit.persona(), 4000)
    assert out.plan == "turning-for-home"
    assert mem.task is not None and mem.task.grasped and mem.task.target == HOME


def test_a_helper_turning_for_home_tells_the_helped_creature(kit):
    task = _task(kind="help", helping="R2", help_episode=3, old=(10, 10))
    out, _ = decide(kit.obs(50, x=85, y=0, holding="Cyl1"), [], ["R1", "R2"], Memory(task=task), kit.persona(), 4000)
    done = [m for m in out.rf if isinstance(m, HelpDone)]
    assert out.plan == "turning-for-home"
    assert [(d.to, d.episode, d.success, d.object) for d in done] == [("R2", 3, True, "Cyl1")]


def test_a_creature_within_arms_length_of_its_target_grabs_it(kit):
    out, mem = decide(kit.obs(50, x=85, y=0), [], ["R1"], Memory(task=_task()), kit.persona(), 4000)
    assert out.plan == "grab-object"
    assert out.arm == ArmCommand(extend=True, direction=0, grasp="Cyl1")
    assert mem.task is not None and mem.task.grasp_tick == 50


def test_a_refused_grasp_means_the_object_is_usurped_and_tracked(kit):
    p = kit.persona()
    _, mem = decide(kit.obs(50, x=85, y=0), [], ["R1", "R2"], Memory(task=_task()), p, 4000)
    out, mem = decide(kit.obs(51, x=85, y=0), [], ["R1", "R2"], mem, p, 4000)
    assert out.plan == "still-trying" and out.arm is None
    assert mem.task is not None and mem.task.usurped_until > 51
    assert [m.object for m in out.rf if isinstance(m, LocateRequest)] == ["Cyl1"]  # re-locate to track it


def test_a_creature_with_a_target_object_far_away_is_still_trying(kit):
    out, _ = decide(kit.obs(50, x=20, y=0), [], ["R1"], Memory(task=_task(located_tick=45)), kit.persona(), 4000)
    assert (out.plan, out.heading, out.speed) == ("still-trying", 0, 5)


def test_a_retrieve_command_starts_by_locating_the_target(kit):
    o = kit.obs(0, commands=[kit.retrieve("R1", "Cyl1")])
    out, mem = decide(o, [], ["B1", "R1", "R2"], Memory(), kit.persona(), 4000)
    assert _kinds(out) == ["task_started"] and out.plan == "still-trying"
    [req] = [m for m in out.rf if isinstance(m, LocateRequest)]
    assert (req.to, req.origin, req.object, req.visited, req.hops) == ("R2", "R1", "Cyl1", ["R1"], 1)
    assert mem.task is not None and mem.task.old == (0, 0)


def test_a_creature_without_a_target_object_is_idle(kit):
    out, _ = decide(kit.obs(50), [], ["R1"], Memory(), kit.persona(), 4000)
    assert out.plan == "idle" and out.speed == 0 and out.rf == []


def test_a_move_to_goes_at_normal_speed_but_does_not_overshoot_the_target(kit):
    task = Task(kind="retrieve", started=0, old=HOME, object="Cyl1", target=(40, 0), located_tick=4)
    out, _ = decide(kit.obs(5, x=17, y=0), [], ["R1"], Memory(task=task), kit.persona(speed=8.0), 4000)
    assert (out.heading, out.speed) == (0, 8)
    out, _ = decide(kit.obs(5, x=37, y=0), [], ["R1"], Memory(task=task), kit.persona(arm_length=1.0), 4000)
    assert (out.heading, out.speed) == (0, 3)


def test_a_creature_making_no_progress_for_ten_ticks_is_stuck(kit):
    marks = [Mark(80.0, t) for t in range(0, 12)]
    mem = Memory(task=_task(located_tick=11), marks=marks, marks_target=CYL, last_move_to=11)
    out, mem = decide(kit.obs(12, x=21, y=0, proximity=kit.ping(0)), [], ["R1", "R2"], mem, kit.persona(), 4000)
    assert _kinds(out) == ["stuck", "help_requested"]
    [req] = [m for m in out.rf if isinstance(m, HelpRequest)]
    assert (req.episode, req.x, req.y) == (1, 36, 0)  # the last obstacle noted: 15 units ahead
    assert mem.rescue is not None and mem.rescue.helper is None


def test_a_creature_running_away_for_more_than_ten_ticks_is_stuck(kit):
    # Progress was good (90 -> 60), but the last unobstructed :move-to was 11 ticks ago.
    mem = Memory(task=_task(located_tick=11), marks=[Mark(90.0, 0), Mark(60.0, 1)], marks_target=CYL, last_move_to=11)
    out, _ = decide(kit.obs(12, x=50, y=0, proximity=kit.ping(90)), [], ["R1"], mem, kit.persona(), 4000)
    assert _kinds(out) == ["stuck", "help_requested"]


def test_a_creature_making_progress_is_not_stuck(kit):
    marks = [Mark(100.0 - 5 * t, t) for t in range(0, 12)]
    mem = Memory(task=_task(located_tick=11), marks=marks, marks_target=CYL, last_move_to=11)
    out, _ = decide(kit.obs(12, x=45, y=0, proximity=kit.ping(90)), [], ["R1"], mem, kit.persona(), 4000)
    assert out.events == [] and out.plan == "still-trying"


def test_a_blocked_creature_with_help_on_the_way_sits_and_waits(kit):
    rescue = Rescue(episode=1, x=36, y=0, request_id=MsgId("R1", 0, 0), request_tick=5, helper="R2", progress_tick=10)
    mem = Memory(task=_task(located_tick=11), rescue=rescue)
    out, _ = decide(kit.obs(12, x=21, y=0), [], ["R1", "R2"], mem, kit.persona(), 4000)
    assert (out.plan, out.speed) == ("waiting-for-help", 0)
    out, _ = decide(kit.obs(12, x=21, y=0, proximity=kit.ping(0)), [], ["R1", "R2"], mem, kit.persona(), 4000)
    assert (out.heading, out.speed) == (180, 1)  # but it still runs away if something comes within range


def test_a_directed_move_arrives_then_returns_to_where_it_started(kit):
    r = kit.Creature(kit.persona(), x=0, y=0)
    net = kit.Net([r], move=True)
    r.commands = [kit.move_cmd("R1", 40, 30)]
    net.run(30)
    kinds = [e.kind for out in r.outputs for e in out.events]
    assert kinds == ["task_started", "arrived", "task_done"]
    assert (abs(r.x) < 5 and abs(r.y) < 5) and r.memory.task is None


def test_a_sleeping_creature_ignores_a_task_until_woken(kit):
    p = kit.persona()
    _, mem = decide(kit.obs(0, commands=[kit.sleep_cmd("R1")]), [], ["R1"], Memory(), p, 4000)
    out, mem = decide(kit.obs(1, commands=[kit.retrieve("R1", "Cyl1")]), [], ["R1"], mem, p, 4000)
    assert [(e.kind, e.reason) for e in out.events] == [("command_ignored", "asleep")] and mem.task is None
    out, mem = decide(kit.obs(2, commands=[kit.wakeup_cmd("R1"), kit.retrieve("R1", "Cyl1")]), [], ["R1"], mem, p, 4000)
    assert [e.kind for e in out.events] == ["task_started"] and mem.task is not None


def test_a_sleeping_creature_ignores_help_requests(kit):
    req = HelpRequest(run=kit.RUN, sender="R2", inc=0, seq=0, tick=0, episode=1, x=5, y=5)
    out, mem = decide(kit.obs(1), [req], ["R1", "R2"], Memory(asleep=True), kit.persona(), 4000)
    assert out.rf == [] and mem.claim is None


def test_a_beacon_ignores_a_retrieve_command(kit):
    p = kit.persona("B1", kind="beacon")
    out, _ = decide(kit.obs(0, commands=[kit.retrieve("B1", "Cyl1")]), [], ["B1"], Memory(), p, 4000)
    assert [(e.kind, e.reason) for e in out.events] == [("command_ignored", "not_a_retriever")]


def test_a_ping_at_the_target_itself_does_not_turn_the_creature_away(kit):
    task = _task(located_tick=45)
    mem = Memory(task=task)
    out, mem = decide(kit.obs(50, x=75, y=0, proximity=kit.ping(0, 18)), [], ["R1"], mem, kit.persona(), 4000)
    assert (out.plan, out.heading, out.speed) == ("still-trying", 0, 5) and mem.notes == []
    out, mem = decide(
        kit.obs(50, x=75, y=0, proximity=kit.ping(90, 18)), [], ["R1"], Memory(task=task), kit.persona(), 4000
    )
    assert out.heading == 315 and len(mem.notes) == 1  # something beside the path still is an obstacle


def test_a_platform_that_did_not_move_as_told_has_bumped_into_something_unseen(kit):
    # Told to move east unobstructed last tick, yet odometry says it did not move: its tow is caught.
    mem = Memory(task=_task(located_tick=10), marks=[Mark(80.0, 10)], marks_target=CYL, last_move_to=10)
    out, mem = decide(kit.obs(11, x=20, y=0, moved=False), [], ["R1"], mem, kit.persona(), 4000)
    assert (out.heading, out.speed) == (90, 3)  # a bump dead ahead: sidestep left of purpose
    assert [(n.ox, n.oy) for n in mem.notes] == [(30, 0)]
    out, _ = decide(
        kit.obs(11, x=20, y=0, moved=True), [], ["R1"], Memory(task=_task(located_tick=10)), kit.persona(), 4000
    )
    assert (out.heading, out.speed) == (0, 5)


def test_a_new_command_replaces_the_task_without_failing_the_new_one(kit):
    mem = Memory(task=_task(located_tick=0))
    o = kit.obs(5, commands=[kit.move_cmd("R1", 50, 50)])
    out, mem = decide(o, [], ["R1"], mem, kit.persona(), 4000)
    assert _kinds(out) == ["task_started"] and mem.task is not None and mem.task.kind == "move"


def test_a_tow_caught_on_a_corner_is_run_away_from_as_the_tow_not_as_the_body(kit):
    # Heading home west with the tow out to the south-east; the tow touches a corner to its south-west
    # (clear way north-east) while the body's ring sees another creature to the east, further off.
    tow = TowPing(angle=300, distance=50, away=45, gap=0)
    mem = Memory(task=_task(target=HOME, grasped=True))
    o = kit.obs(50, x=60, y=0, holding="Cyl1", proximity=kit.ping(0, 30), tow_proximity=tow)
    out, mem = decide(o, [], ["R1"], mem, kit.persona(), 4000)
    # Escape along `away` (45), purpose home (180): their circular mean, at the mean speed of 1 and 5.
    assert (out.plan, out.heading, out.speed) == ("heading-home", 112, 3)
    assert [(n.ox, n.oy) for n in mem.notes] == [(85, -43)]  # the corner, where it is


def test_a_body_obstruction_nearer_than_the_tows_is_the_one_run_away_from(kit):
    tow = TowPing(angle=300, distance=50, away=45, gap=6)
    mem = Memory(task=_task(target=HOME, grasped=True))
    o = kit.obs(50, x=60, y=0, holding="Cyl1", proximity=kit.ping(90, 12), tow_proximity=tow)
    out, _ = decide(o, [], ["R1"], mem, kit.persona(), 4000)
    assert out.heading == 225  # escape 270 and purpose 180
