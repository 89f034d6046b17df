"""`:help-with obstacle`: exactly one helper, repaired confirms, silent helpers, and the whole rescue."""

from __future__ import annotations

import math

from coop_actors.behaviours import Mark, Memory, Rescue, Task, decide
from coop_actors.behaviours.tunables import HELP_CLEAR, RETRIEVE_SPEED
from protocol.messages import (
    HelpCancel,
    HelpClaim,
    HelpConfirm,
    HelpDone,
    HelpProgress,
    HelpRequest,
    LocateRequest,
    MsgId,
    SenseRequest,
    VisionResult,
)

TARGET = (100, 0)


def _stuck_requester(kit, name="R1"):
    """A retriever about to find itself stuck: no progress for a dozen ticks and something ahead."""
    task = Task(kind="retrieve", started=0, old=(0, 0), object="Cyl1", target=TARGET, located_tick=0)
    marks = [Mark(80.0, t) for t in range(-12, 0)]
    mem = Memory(task=task, marks=marks, marks_target=TARGET, last_move_to=-1)
    r = kit.Creature(kit.persona(name), x=21, y=0, memory=mem)
    r.ping = kit.ping(0)
    return r


def _cylinder_seer(name, req: SenseRequest) -> VisionResult:
    if req.request == "identify":
        return VisionResult(request="identify", found=True, object="Tri4", x=40, y=0)
    return VisionResult(request="locate", found=True, object=req.object, x=TARGET[0], y=TARGET[1])


def test_exactly_one_helper_is_confirmed_when_two_claim(kit):
    r1 = _stuck_requester(kit)
    h1, h2 = kit.Creature(kit.persona("H1"), x=50, y=50), kit.Creature(kit.persona("H2"), x=-50, y=50)
    net = kit.Net([h1, h2, r1])
    net.run(4)
    claims = net.sent(HelpClaim)
    assert sorted(c.sender for c in claims) == ["H1", "H2"]
    confirms = net.sent(HelpConfirm, "R1")
    assert {c.helper for c in confirms} == {"H1"} and len(confirms) == 2
    assert {c.cause for c in confirms} == {MsgId("H1", 0, claims[0].seq)}  # the re-send keeps its cause
    [claimed] = net.events("help_claimed")
    assert (claimed.creature, claimed.other) == ("H1", "R1")
    assert h1.memory.task is not None and h1.memory.task.kind == "help" and h1.memory.task.helping == "R1"
    assert h2.memory.task is None and h2.memory.claim is None
    assert r1.memory.rescue is not None and r1.memory.rescue.helper == "H1"


def test_the_confirmed_helper_asks_to_identify_the_object_at_the_obstacle(kit):
    r1 = _stuck_requester(kit)
    h1 = kit.Creature(kit.persona("H1"), x=50, y=50)
    net = kit.Net([h1, r1])
    net.run(4)
    [ask] = net.sent(LocateRequest, "H1")
    [req] = net.sent(HelpRequest, "R1")
    assert (ask.to, ask.object, ask.at_x, ask.at_y) == ("R1", None, req.x, req.y)
    assert h1.memory.task is not None and h1.memory.task.old == (50, 50)  # where it heard the request


def test_a_lost_confirm_is_repaired_by_the_claim_resend(kit):
    lost: list[int] = []

    def drop(m, to):
        if isinstance(m, HelpConfirm) and to == "H1" and not lost:
            lost.append(m.seq)
            return True
        return False

    r1 = _stuck_requester(kit)
    h1 = kit.Creature(kit.persona("H1"), x=50, y=50)
    net = kit.Net([h1, r1], drop=drop)
    net.run(12)
    claims = net.sent(HelpClaim, "H1")
    assert [c.tick for c in claims] == [1, 9] and claims[0].cause == claims[1].cause
    confirms = net.sent(HelpConfirm, "R1")
    assert [(c.tick, c.helper, c.cause) for c in confirms] == [
        (t, "H1", MsgId("H1", 0, claims[0].seq)) for t in (2, 10)
    ]
    [claimed] = net.events("help_claimed")
    assert claimed.tick == 11


def test_a_silent_helper_is_detected_by_timeout_and_help_is_requested_again(kit):
    r1 = _stuck_requester(kit)
    h1 = kit.Creature(kit.persona("H1"), x=50, y=50)
    net = kit.Net([h1, r1], drop=lambda m, to: m.sender == "H1" and not isinstance(m, HelpClaim))
    net.run(70)
    [confirm, *_] = net.sent(HelpConfirm, "R1")
    [timeout] = net.events("help_timeout", "R1")
    assert timeout.helper == "H1" and timeout.tick == confirm.tick + 61
    [cancel] = net.sent(HelpCancel, "R1")
    assert (cancel.episode, cancel.helper, cancel.tick) == (1, "H1", timeout.tick)
    assert [(m.episode, m.tick) for m in net.sent(HelpRequest, "R1")] == [(1, 0), (2, timeout.tick)]


def test_a_requester_nobody_answers_rebroadcasts_then_steps_aside_and_keeps_its_task(kit):
    r1 = _stuck_requester(kit)
    beacon = kit.Creature(kit.persona("B1", kind="beacon"))
    net = kit.Net([beacon, r1], vision=_cylinder_seer)
    net.run(170)
    assert [m.tick for m in net.sent(HelpRequest, "R1")] == [0, 40, 80, 120]
    assert net.events("task_failed", "R1") == []  # Table 2 has no failure row: it never gives up
    [detour] = net.events("detour", "R1")
    assert detour.tick == 160
    assert [m.episode for m in net.sent(HelpCancel, "R1")] == [1]
    assert r1.memory.task is not None and r1.memory.detour == (detour.x, detour.y)


def test_a_whole_rescue_moves_the_obstacle_clear_of_the_spot_and_frees_the_requester(kit):
    r1 = _stuck_requester(kit)
    h1 = kit.Creature(kit.persona("H1"), x=80, y=0)
    beacon = kit.Creature(kit.persona("B1", kind="beacon"))
    net = kit.Net([beacon, h1, r1], vision=_cylinder_seer, move=True)
    grabbed_at = None
    for _ in range(60):
        outs = net.step()
        arm = outs["H1"].arm
        if arm is not None and arm.grasp is not None:
            h1.holding = arm.grasp  # the world grants the grasp
            grabbed_at = (h1.x, h1.y)
        elif arm is not None and arm.release:
            h1.holding = None
        if any(isinstance(m, HelpDone) for m in outs["H1"].rf):
            r1.ping = None  # the obstacle is on its way out of R1's path
    kinds = [e.kind for out in h1.outputs for e in out.events]
    assert kinds == ["help_claimed", "located", "help_done"]
    done = net.sent(HelpDone, "H1")[0]
    assert (done.to, done.episode, done.success, done.object) == ("R1", 1, True, "Tri4")
    assert r1.memory.rescue is None and h1.memory.task is None and h1.holding is None
    plans = [out.plan for out in h1.outputs]
    assert plans.index("grab-object") < plans.index("turning-for-home") < plans.index("heading-home")
    # It heard the request 44 units from the blocked spot, so home is too near: a tow moves with its holder,
    # and the helper goes HELP_CLEAR on from where it grasped the obstacle, which goes as far.
    assert plans.index("heading-home") < plans.index("done")
    assert grabbed_at is not None and math.dist((h1.x, h1.y), grabbed_at) >= HELP_CLEAR


def test_a_helper_that_grasps_near_the_rim_tows_the_obstacle_clear_of_the_spot_and_inside_the_work_area(kit):
    # H1 heard the request next to the obstacle, which lies between it and the centre: straight away from the
    # spot is out of the work area, so it turns for a clear home that keeps itself and its tow inside.
    task = Task(kind="help", started=0, old=(360, 20), helping="R1", help_episode=1, object="Tri4", target=(355, 0))
    p = kit.persona("H1", area=400.0)
    out, mem = decide(kit.obs(5, x=370, y=0, holding="Tri4"), [], ["H1", "R1"], Memory(task=task), p, 4000)
    assert out.plan == "turning-for-home" and mem.task is not None
    home, off = mem.task.old, mem.task.tow_offset
    assert off == (-15, 0) and mem.task.target == home
    assert math.dist(home, (370, 0)) >= HELP_CLEAR + RETRIEVE_SPEED  # the tow goes as far as its holder
    assert math.hypot(*home) + p.radius <= 400 and math.hypot(home[0] + off[0], home[1] + off[1]) + p.radius <= 400


def test_a_helper_whose_home_is_far_enough_tows_the_obstacle_home(kit):
    task = Task(kind="help", started=0, old=(200, 0), helping="R1", help_episode=1, object="Tri4", target=(355, 0))
    out, mem = decide(
        kit.obs(5, x=370, y=0, holding="Tri4"), [], ["H1", "R1"], Memory(task=task), kit.persona("H1", area=400.0), 4000
    )
    assert out.plan == "turning-for-home" and mem.task is not None and mem.task.old == (200, 0)


def _helper_stuck_on_its_way(kit, **task_fields):
    """A helper on its way to the obstacle at TARGET, with no progress for a dozen ticks and something ahead."""
    task = Task(
        kind="help",
        started=0,
        old=(0, 0),
        helping="R1",
        help_episode=1,
        object="Tri4",
        target=TARGET,
        located_tick=0,
        spare="Cyl1",
        **task_fields,
    )
    marks = [Mark(80.0, t) for t in range(-12, 0)]
    mem = Memory(task=task, marks=marks, marks_target=TARGET, last_move_to=-1)
    o = kit.obs(0, x=21, y=0, proximity=kit.ping(0))
    return decide(o, [], ["H1", "R1"], mem, kit.persona("H1", area=400.0), 4000)


def test_a_helper_stuck_on_its_way_out_clears_what_blocks_it_first_and_never_takes_the_tow_for_it(kit):
    out, mem = _helper_stuck_on_its_way(kit)
    assert [e.kind for e in out.events] == ["stuck"]
    [ask] = [m for m in out.rf if isinstance(m, LocateRequest)]
    stuck = out.events[0]
    assert ask.object is None and (ask.at_x, ask.at_y) == (stuck.x, stuck.y) and ask.exclude == "Cyl1"
    assert mem.task is not None and mem.task.kind == "help" and mem.task.rerouted
    assert mem.task.object is None and mem.task.help_at == (stuck.x, stuck.y) and mem.marks == []


def test_a_helper_stuck_again_after_its_one_reroute_gives_the_help_up(kit):
    out, mem = _helper_stuck_on_its_way(kit, rerouted=True)
    assert [e.kind for e in out.events][:2] == ["stuck", "help_done"]
    assert out.events[1].reason == "stuck" and mem.task is None
    [done] = [m for m in out.rf if isinstance(m, HelpDone)]
    assert (done.to, done.success) == ("R1", False)


def test_a_helper_sends_heartbeats_while_it_works(kit):
    task = Task(kind="help", started=0, old=(0, 0), helping="R1", help_episode=4, progress_tick=0, locate_key=99)
    mem = Memory(task=task)
    beats = []
    for t in range(1, 32):
        out, mem = decide(kit.obs(t), [], ["H1", "R1"], mem, kit.persona("H1"), 4000)
        beats += [(m.tick, m.to, m.episode, m.phase) for m in out.rf if isinstance(m, HelpProgress)]
    assert beats == [(t, "R1", 4, "identifying") for t in (10, 20, 30)]


def test_the_helped_creature_clears_its_blocking_obstacle_when_told_and_resumes(kit):
    rescue = Rescue(episode=2, x=36, y=0, request_id=MsgId("R1", 0, 3), request_tick=5, helper="H1", progress_tick=9)
    task = Task(kind="retrieve", started=0, old=(0, 0), object="Cyl1", target=TARGET, located_tick=5)
    mem = Memory(task=task, rescue=rescue, marks=[Mark(80.0, 1)], marks_target=TARGET, last_move_to=4)
    done = HelpDone(run=kit.RUN, sender="H1", inc=0, seq=7, tick=9, to="R1", episode=2)
    out, mem = decide(kit.obs(10, x=21, y=0), [done], ["H1", "R1"], mem, kit.persona("R1"), 4000)
    assert mem.rescue is None and out.plan == "still-trying" and out.speed == 5
    assert [(m.dist, m.tick) for m in mem.marks] == [(79.0, 10), (79.0, 10)]  # a fresh history: not stuck at once


def test_a_busy_retriever_does_not_claim_a_help_request(kit):
    req = HelpRequest(run=kit.RUN, sender="R2", inc=0, seq=0, tick=0, episode=1, x=5, y=5)
    task = Task(kind="move", started=0, old=(0, 0), target=(9, 9), goal=(9, 9), phase="out")
    out, mem = decide(kit.obs(1), [req], ["R1", "R2"], Memory(task=task), kit.persona(), 4000)
    assert [m for m in out.rf if isinstance(m, HelpClaim)] == [] and mem.claim is None


def test_an_unconfirmed_claim_is_resent_three_times_then_forgotten(kit):
    req = HelpRequest(run=kit.RUN, sender="R2", inc=0, seq=4, tick=0, episode=1, x=5, y=5)
    p, mem, sent = kit.persona(), Memory(), []
    for t in range(1, 45):
        out, mem = decide(kit.obs(t), [req] if t == 1 else [], ["R1", "R2"], mem, p, 4000)
        sent += [(m.tick, m.cause) for m in out.rf if isinstance(m, HelpClaim)]
    assert sent == [(t, MsgId("R2", 0, 4)) for t in (1, 9, 17, 25)]
    assert mem.claim is None
