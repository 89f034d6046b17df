"""The single locate request thread: hop by hop through the roster, with retries, timeouts and repairs."""

from __future__ import annotations

import itertools

from coop_actors.behaviours import Memory, decide
from coop_actors.behaviours.locate import next_hop
from coop_actors.behaviours.tunables import LOCATE_RETRY_EVERY
from protocol.messages import LocateReply, LocateRequest, MsgId, SenseRequest, VisionResult


def _sees(table):
    """A vision oracle: which beacon answers what, by object name."""

    def vision(name, req: SenseRequest) -> VisionResult:
        answer = table.get(name, {}).get(req.object or "at")
        if answer is None:
            return VisionResult(request=req.request, found=False, object=req.object, reason="not_found")
        return answer

    return vision


CYL_SEEN = VisionResult(request="locate", found=True, object="Cyl1", x=50, y=60)
CYL_HIDDEN = VisionResult(request="locate", found=False, object="Cyl1", reason="obstructed", obstructed_by=["Block2"])


def _ann_bob_cat(kit, **net):
    ann = kit.Creature(kit.persona("Ann"))
    bob = kit.Creature(kit.persona("Bob", kind="wanderer"))
    cat = kit.Creature(kit.persona("Cat", kind="beacon"))
    ann.commands = [kit.retrieve("Ann", "Cyl1")]
    return ann, bob, cat, kit.Net([ann, bob, cat], **net)


def test_the_next_hop_is_the_first_unvisited_creature_after_me_in_roster_order():
    roster = ["Ann", "Bob", "Cat", "Dan"]
    assert next_hop(roster, "Cat", ["Cat"]) == "Dan"
    assert next_hop(roster, "Cat", ["Cat", "Dan"]) == "Ann"
    assert next_hop(roster, "Bob", ["Ann", "Bob", "Cat", "Dan"]) is None


def test_the_next_hop_is_a_creature_heard_to_have_vision_before_any_blind_one():
    roster = ["Ann", "Bob", "Cat", "Dan"]
    assert next_hop(roster, "Ann", ["Ann"], seers=["Dan"]) == "Dan"
    assert next_hop(roster, "Ann", ["Ann", "Dan"], seers=["Dan"]) == "Bob"  # the seer was asked: roster order
    assert next_hop(roster, "Ann", ["Ann"], seers=["Eve"]) == "Bob"  # a seer that left the roster is not asked


def test_a_creature_that_heard_a_beacon_answer_asks_it_first_next_time(kit):
    ann, bob, _, net = _ann_bob_cat(kit, vision=_sees({"Cat": {"Cyl1": CYL_SEEN}}))
    net.run(6)
    assert ann.memory.seers == ["Cat"] and bob.memory.seers == ["Cat"]  # Bob carried the answer back
    ann.commands = [kit.retrieve("Ann", "Cyl1")]
    net.run(4)
    asks = net.sent(LocateRequest, "Ann")
    assert [(m.to, m.hops) for m in asks] == [("Bob", 1), ("Cat", 1)]
    assert [e.hops for e in net.events("located", "Ann")] == [2, 1]


def test_a_locate_travels_through_three_creatures_and_back_hop_by_hop(kit):
    ann, bob, cat, net = _ann_bob_cat(kit, vision=_sees({"Cat": {"Cyl1": CYL_SEEN}}))
    net.run(6)
    [a_req] = net.sent(LocateRequest, "Ann")
    [b_req] = net.sent(LocateRequest, "Bob")
    assert (a_req.to, a_req.visited, a_req.hops, a_req.cause) == ("Bob", ["Ann"], 1, None)
    assert (b_req.to, b_req.visited, b_req.hops, b_req.origin) == ("Cat", ["Ann", "Bob"], 2, "Ann")
    assert b_req.cause == MsgId("Ann", 0, a_req.seq)
    [c_rep] = net.sent(LocateReply, "Cat")
    [b_rep] = net.sent(LocateReply, "Bob")
    assert (c_rep.to, c_rep.cause, c_rep.by, c_rep.hops) == ("Bob", MsgId("Bob", 0, b_req.seq), "Cat", 2)
    assert (b_rep.to, b_rep.cause, b_rep.x, b_rep.y) == ("Ann", MsgId("Ann", 0, a_req.seq), 50, 60)
    [located] = net.events("located", "Ann")
    assert (located.object, located.by, located.hops) == ("Cyl1", "Cat", 2)
    assert ann.memory.task is not None and ann.memory.task.target == (50, 60)
    assert bob.memory.relays == [] and cat.memory.relays == []


def test_a_lost_hop_is_retried_twice_then_the_next_creature_is_asked(kit):
    *_, net = _ann_bob_cat(kit, vision=_sees({"Cat": {"Cyl1": CYL_SEEN}}), drop=lambda m, to: to == "Bob")
    net.run(40)
    asks = net.sent(LocateRequest, "Ann")
    assert [(m.tick, m.to) for m in asks] == [(0, "Bob"), (12, "Bob"), (24, "Bob"), (36, "Cat")]
    first = MsgId("Ann", 0, asks[0].seq)
    assert [m.cause for m in asks[1:3]] == [first, first]  # same hop: linked to its first attempt
    assert all(m.visited == ["Ann"] and m.hops == 1 for m in asks[:3])
    assert asks[3].visited == ["Ann", "Bob"]
    [located] = net.events("located", "Ann")
    assert (located.by, located.hops, located.tick) == ("Cat", 1, 39)


def test_a_hop_that_left_the_roster_is_skipped_at_once(kit):
    p = kit.persona("Ann")
    _, mem = decide(kit.obs(0, commands=[kit.retrieve("Ann", "Cyl1")]), [], ["Ann", "Bob", "Cat"], Memory(), p, 4000)
    out, _ = decide(kit.obs(1), [], ["Ann", "Cat"], mem, p, 4000)
    [ask] = [m for m in out.rf if isinstance(m, LocateRequest)]
    assert (ask.to, ask.visited) == ("Cat", ["Ann", "Bob"])


def test_nobody_seeing_the_object_is_a_definite_failure_naming_the_obstruction(kit):
    ann = kit.Creature(kit.persona("Ann"))
    cat = kit.Creature(kit.persona("Cat", kind="beacon"))
    dan = kit.Creature(kit.persona("Dan", kind="beacon"))
    ann.commands = [kit.retrieve("Ann", "Cyl1")]
    net = kit.Net([ann, cat, dan], vision=_sees({"Cat": {"Cyl1": CYL_HIDDEN}}))
    net.run(8)
    [cat_fwd] = net.sent(LocateRequest, "Cat")
    assert (cat_fwd.to, cat_fwd.visited) == ("Dan", ["Ann", "Cat"])
    [dan_rep] = net.sent(LocateReply, "Dan")
    assert (dan_rep.found, dan_rep.reason) == (False, "no_beacon_saw_it")
    [failed] = net.events("locate_failed", "Ann")
    assert failed.reason == "obstructed:Block2"


def test_a_target_nobody_sees_is_asked_for_again_less_often_and_the_task_never_fails(kit):
    ann = kit.Creature(kit.persona("Ann"))
    cat = kit.Creature(kit.persona("Cat", kind="beacon"))
    ann.commands = [kit.retrieve("Ann", "Cyl1")]
    net = kit.Net([ann, cat], vision=_sees({}))
    net.run(1000)
    ticks = [e.tick for e in net.events("locate_failed", "Ann")]
    gaps = [b - a for a, b in itertools.pairwise(ticks)]
    assert len(ticks) >= 4 and all(later > earlier for earlier, later in itertools.pairwise(gaps))
    assert net.events("task_failed", "Ann") == []
    assert ann.memory.task is not None and ann.memory.task.object == "Cyl1"


def test_an_obstructed_view_keeps_the_creature_asking_at_its_retry_interval_and_never_fails_the_task(kit):
    ann = kit.Creature(kit.persona("Ann"))
    cat = kit.Creature(kit.persona("Cat", kind="beacon"))
    ann.commands = [kit.retrieve("Ann", "Cyl1")]
    net = kit.Net([ann, cat], vision=_sees({"Cat": {"Cyl1": CYL_HIDDEN}}))
    net.run(300)
    assert net.events("task_failed", "Ann") == []  # things move: an obstructed view may clear
    fails = net.events("locate_failed", "Ann")
    assert len(fails) >= 5 and all(f.reason.startswith("obstructed") for f in fails)
    gaps = [b.tick - a.tick for a, b in itertools.pairwise(fails)]
    assert min(gaps) >= LOCATE_RETRY_EVERY


def _request(kit, seq=0, cause=None, to="Cat", sender="Ann", **kw):
    return LocateRequest(
        run=kit.RUN, sender=sender, inc=0, seq=seq, tick=0, to=to, origin="Ann", visited=["Ann"], cause=cause, **kw
    )


def test_a_duplicated_request_is_handled_once(kit):
    p = kit.persona("Cat", kind="beacon")
    req = _request(kit, object="Cyl1")
    out, mem = decide(kit.obs(1), [req, req], ["Ann", "Cat"], Memory(), p, 4000)
    assert out.sense == [SenseRequest("locate", object="Cyl1")] and len(mem.relays) == 1
    out, mem = decide(kit.obs(2, vision=[CYL_SEEN]), [req], ["Ann", "Cat"], mem, p, 4000)
    assert len([m for m in out.rf if isinstance(m, LocateReply)]) == 1 and out.sense == []
    out, mem = decide(kit.obs(3), [req], ["Ann", "Cat"], mem, p, 4000)
    assert out.rf == [] and out.sense == []


def test_a_retried_request_gets_the_lost_reply_again_without_looking_again(kit):
    p = kit.persona("Cat", kind="beacon")
    req = _request(kit, object="Cyl1")
    _, mem = decide(kit.obs(1), [req], ["Ann", "Cat"], Memory(), p, 4000)
    _, mem = decide(kit.obs(2, vision=[CYL_SEEN]), [], ["Ann", "Cat"], mem, p, 4000)
    retry = _request(kit, seq=5, cause=MsgId("Ann", 0, 0), object="Cyl1")
    out, _ = decide(kit.obs(13), [retry], ["Ann", "Cat"], mem, p, 4000)
    [rep] = out.rf
    assert isinstance(rep, LocateReply) and out.sense == []
    assert (rep.cause, rep.found, rep.x, rep.y) == (MsgId("Ann", 0, 5), True, 50, 60)


def test_a_retry_of_a_request_still_in_hand_starts_nothing_new(kit):
    p = kit.persona("Bob", kind="wanderer")
    roster = ["Ann", "Bob", "Cat"]
    out, mem = decide(kit.obs(1), [_request(kit, to="Bob", object="Cyl1")], roster, Memory(), p, 4000)
    [fwd] = [m for m in out.rf if isinstance(m, LocateRequest)]
    retry = _request(kit, seq=5, to="Bob", cause=MsgId("Ann", 0, 0), object="Cyl1")
    out, mem = decide(kit.obs(5), [retry], roster, mem, p, 4000)
    assert [m for m in out.rf if isinstance(m, LocateRequest | LocateReply)] == [] and len(mem.relays) == 1
    reply = LocateReply(
        run=kit.RUN, sender="Cat", inc=0, seq=0, tick=5, to="Bob", cause=MsgId("Bob", 0, fwd.seq), found=True, x=1, y=2
    )
    out, mem = decide(kit.obs(6), [reply], roster, mem, p, 4000)
    [rep] = [m for m in out.rf if isinstance(m, LocateReply)]
    assert (rep.to, rep.cause, rep.x, rep.y) == ("Ann", MsgId("Ann", 0, 5), 1, 2) and mem.relays == []


def test_a_beacon_that_keeps_moving_passes_the_request_on(kit):
    p = kit.persona("Cat", kind="beacon")
    moving = VisionResult(request="identify", found=False, x=5, y=5, reason="moving")
    _, mem = decide(kit.obs(1), [_request(kit, at_x=5, at_y=5)], ["Ann", "Cat", "Dan"], Memory(), p, 4000)
    senses = []
    for t in range(2, 6):
        out, mem = decide(kit.obs(t, vision=[moving]), [], ["Ann", "Cat", "Dan"], mem, p, 4000)
        senses += out.sense
        if out.rf:
            break
    assert senses == [SenseRequest("identify", x=5, y=5)] * 2
    [fwd] = out.rf
    assert isinstance(fwd, LocateRequest) and (fwd.to, fwd.at_x, fwd.at_y, fwd.hops) == ("Dan", 5, 5, 2)


def test_a_request_at_the_hop_limit_fails_instead_of_travelling_on(kit):
    p = kit.persona("Bob", kind="wanderer")
    req = _request(kit, to="Bob", object="Cyl1", hops=12)
    out, _ = decide(kit.obs(1), [req], ["Ann", "Bob", "Cat"], Memory(), p, 4000)
    [rep] = [m for m in out.rf if isinstance(m, LocateReply)]
    assert (rep.found, rep.reason, rep.to) == (False, "hop_limit", "Ann")


def test_a_failed_relocate_of_a_target_still_believed_in_place_does_not_count_against_the_task(kit):
    ann = kit.Creature(kit.persona("Ann"))
    cat = kit.Creature(kit.persona("Cat", kind="beacon"))
    ann.commands = [kit.retrieve("Ann", "Cyl1")]
    seen = {"Cat": {"Cyl1": VisionResult(request="locate", found=True, object="Cyl1", x=2000, y=0)}}
    net = kit.Net([ann, cat], vision=_sees(seen), move=True)
    net.run(10)
    seen.clear()  # from now on nobody sees it
    net.run(200)
    assert len(net.events("locate_failed", "Ann")) >= 4 and net.events("task_failed", "Ann") == []
    assert ann.memory.task is not None and ann.memory.task.target == (2000, 0) and ann.x > 900
