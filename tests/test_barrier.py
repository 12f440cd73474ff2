"""The supervisor's barrier (common.protocol.barrier) and the target protocol, decision by decision.

A tiny scenario (3 agents in a row, 2 targets, fictitious boundaries) is driven by hand: each
event in, the exact actions out.
"""

from __future__ import annotations

import pytest

from covtrack.common.centralized import step_rect, target_positions
from covtrack.common.control.lloyd import Params
from covtrack.common.protocol import messages as m
from covtrack.common.protocol.actions import (
    Advance,
    Completed,
    End,
    Forget,
    Respawn,
    Send,
    Started,
    Wait,
)
from covtrack.common.protocol.barrier import Barrier, Phase, Timeouts
from covtrack.common.protocol.link import round_of
from covtrack.common.protocol.target import TargetProtocol
from covtrack.common.scenario.schema import from_dict

SUP = ("supervisor", 0)
AGENTS = [("agent", i) for i in range(3)]
TARGETS = [("target", t) for t in range(2)]


def scenario(steps: int = 3, method: str = "boundaries", **faults):
    raw = {"run": {"steps": steps},
           "agents": {"positions": [[0.0, 0.0], [3.0, 0.0], [6.0, 0.0]]},
           "tracking": {"method": method, "area": [-5.0, 15.0, -5.0, 15.0]},
           "targets": {"formation": {"kind": "grid", "rows": 1, "cols": 2, "center": [3.0, 1.0]},
                       "motion": {"kind": "linear", "velocity_m_per_step": [0.5, 0.0]}},
           "faults": faults}
    return from_dict(raw)


def barrier(sc=None, **kw) -> Barrier:
    sc = sc or scenario()
    return Barrier(sc, Params.from_scenario(sc), can_respawn=kw.pop("can_respawn", True), **kw)


def sends(actions) -> list[tuple[int, tuple, str, int]]:
    """(round, destination, kind, step) of every Send."""
    return [(a.round, a.dst, a.msg.KIND, a.msg.step) for a in actions if isinstance(a, Send)]


def others(actions) -> list:
    return [a for a in actions if not isinstance(a, Send)]


def ready(bar: Barrier) -> list:
    out = bar.start()
    for who in AGENTS + TARGETS:
        out += bar.on_alive(who)
    return out


def target_pos(bar: Barrier, rnd: int, k: int, ids=(0, 1)) -> list:
    out = []
    for t, o in enumerate(target_positions(scenario(), k)):
        if t in ids:
            out += bar.handle(("target", t), rnd, m.TargetPos(k, t, o))
    return out


def done_msg(k: int, i: int, goal=None) -> m.Done:
    p = (3.0 * i, 0.0)
    return m.Done(k, i, p, goal or (p[0] + 0.1, 0.0), p, (p, (p[0] + 1, 0.0), (p[0], 1.0)), (),
                  (), False, {})


def dones(bar: Barrier, rnd: int, k: int, ids=(0, 1, 2)) -> list:
    out = []
    for i in ids:
        out += bar.handle(("agent", i), rnd, done_msg(k, i))
    return out


def test_one_step_message_by_message():
    bar = barrier()
    assert bar.start() == [Wait(60.0)]
    assert bar.on_alive(("agent", 0)) == [] and bar.phase is Phase.WAITING
    out = []
    for who in AGENTS[1:] + TARGETS:
        out += bar.on_alive(who)
    r0, r1 = round_of(0, 0), round_of(1, 0)
    assert others(out) == [Advance(r0), Wait(60.0)]
    assert sends(out) == [(r0, t, "StepPrepare", 0) for t in TARGETS]
    assert out[1].msg.live == (0, 1, 2)
    assert target_pos(bar, r0, 0, ids=(1,)) == []
    out = target_pos(bar, r0, 0, ids=(0,))
    rect, boundary = step_rect(bar.params, bar.positions, target_positions(scenario(), 0))
    assert sends(out) == ([(r0, a, "StepStart", 0) for a in AGENTS]
                          + [(r0, ("agent", i), "Rect", 0) for i in boundary]
                          + [(r1, t, "StepPrepare", 1) for t in TARGETS])  # o(1) in advance
    assert out[0].msg == m.StepStart(0, tuple(boundary), (0, 1, 2), (0, 1), (1, 2))
    assert [out[i].msg.in_range for i in (1, 2)] == [(0, 2), (0, 1)]  # r = 6: 0 and 2 touch
    assert others(out) == [Started(0, 0), Wait(60.0)]
    assert [a.msg.rect for a in out if isinstance(a, Send) and a.msg.KIND == "Rect"][0] == rect
    assert dones(bar, r0, 0, ids=(0, 2)) == []
    out = dones(bar, r0, 0, ids=(1,))
    (completed,) = [a for a in out if isinstance(a, Completed)]
    assert completed.step == 0 and sorted(completed.done) == [0, 1, 2]
    assert [a["goal"] for a in completed.record["agents"]] == [[0.1, 0.0], [3.1, 0.0], [6.1, 0.0]]
    assert others(out)[1:] == [Advance(r1), Wait(60.0)] and sends(out) == []  # asked already
    assert bar.positions == {0: (0.1, 0.0), 1: (3.1, 0.0), 2: (6.1, 0.0)}


def test_target_positions_asked_in_advance_start_the_next_step_at_once():
    bar = barrier()
    ready(bar)
    r0, r1 = round_of(0, 0), round_of(1, 0)
    target_pos(bar, r0, 0)
    assert target_pos(bar, r1, 1) == []  # kept: a later round that was asked for
    out = dones(bar, r0, 0)
    assert [type(a).__name__ for a in others(out)] == ["Completed", "Advance", "Wait", "Started",
                                                       "Wait"]
    assert (r1, ("agent", 0), "StepStart", 1) in sends(out)


def test_the_last_step_ends_the_run_and_stop_reaches_every_process():
    bar = barrier(scenario(steps=1))
    ready(bar)
    out = target_pos(bar, round_of(0, 0), 0)
    assert not any(k == "StepPrepare" for _, _, k, _ in sends(out))  # no step 1
    out = dones(bar, round_of(0, 0), 0)
    assert isinstance(out[0], Completed) and out[-1] == End(None)
    assert bar.phase is Phase.ENDED
    stop = bar.stop("completed", 0)
    assert sends(stop) == [(round_of(1, 0), w, "Stop", 0) for w in AGENTS + TARGETS]


def test_old_duplicate_and_misaddressed_messages_are_ignored():
    bar = barrier()
    ready(bar)
    r0 = round_of(0, 0)
    target_pos(bar, r0, 0)
    assert bar.handle(("agent", 0), r0 - 1, done_msg(0, 0)) == []  # an older round
    assert bar.handle(("agent", 1), r0, done_msg(0, 0)) == []  # not the sender it names
    assert bar.handle(("agent", 0), r0, done_msg(1, 0)) == []  # another step
    assert bar.handle(("agent", 0), round_of(0, 7), done_msg(0, 0)) == []  # never asked for
    assert bar.handle(("agent", 0), r0, done_msg(0, 0)) == []
    assert bar.handle(("agent", 0), r0, done_msg(0, 0, goal=(9.0, 9.0))) == []  # duplicate
    assert bar.counters == {"stale": 2, "unexpected": 3}
    out = dones(bar, r0, 0, ids=(1, 2))
    assert out[0].done[0].goal == (0.1, 0.0)


def test_a_missing_done_times_out_into_a_respawn_and_a_redo_at_the_next_attempt():
    bar = barrier()
    ready(bar)
    r0, r1 = round_of(0, 0), round_of(0, 1)
    target_pos(bar, r0, 0)
    dones(bar, r0, 0, ids=(0, 1))
    out = bar.on_timeout(at=12.5)
    assert out == [Forget(("agent", 2)), Respawn(("agent", 2), (6.0, 0.0), 0.0), Wait(60.0)]
    assert bar.events.lost == [{"process": "agent:2", "time": 12.5}]
    assert bar.phase is Phase.WAITING
    out = bar.on_alive(("agent", 2))
    assert others(out) == [Advance(r1), Wait(60.0)]
    assert sends(out) == [(r1, t, "StepPrepare", 0) for t in TARGETS]  # a fresh round
    assert bar.handle(("agent", 0), r0, done_msg(0, 0)) == []  # late Done of the old round
    out = target_pos(bar, r1, 0)
    # step 1 was asked for in round_of(1, 0), which carried the lost agent's messages
    assert (round_of(1, 1), ("target", 0), "StepPrepare", 1) in sends(out)
    out = dones(bar, r1, 0)
    assert isinstance(out[0], Completed) and bar.events.redone_steps == 1
    assert out[1] == Advance(round_of(1, 1))


def test_without_a_launcher_a_timeout_aborts_naming_who_is_missing():
    bar = barrier(can_respawn=False)
    ready(bar)
    target_pos(bar, round_of(0, 0), 0, ids=(1,))
    assert bar.on_timeout(at=0.0) == [End("timed out waiting for TargetPos(0) from [0]")]


def test_losses_close_together_are_recovered_in_one_attempt():
    bar = barrier(timeouts=Timeouts(gather_s=0.25))
    ready(bar)
    target_pos(bar, round_of(0, 0), 0)
    assert bar.on_lost(("agent", 1), at=1.0) == [Wait(0.25)]
    assert bar.on_lost(("target", 0), at=1.1) == []
    assert bar.on_lost(("target", 0), at=1.2) == []  # told twice
    assert bar.handle(("agent", 0), round_of(0, 0), done_msg(0, 0)) == []  # gathering
    out = bar.on_timeout(at=1.3)
    assert out == [Forget(("agent", 1)), Forget(("target", 0)),
                   Respawn(("agent", 1), (3.0, 0.0), 0.0), Respawn(("target", 0), None, 0.0),
                   Wait(60.0)]
    assert [e["process"] for e in bar.events.lost] == ["agent:1", "target:0"]
    assert bar.on_alive(("agent", 1)) == []
    assert sends(bar.on_alive(("target", 0)))[0][0] == round_of(0, 1)


def test_a_loss_while_waiting_for_a_respawn_is_respawned_too_in_the_same_attempt():
    bar = barrier()
    ready(bar)
    bar.on_lost(("agent", 0), at=1.0)
    bar.on_timeout(at=2.0)
    assert bar.on_lost(("agent", 2), at=3.0) == [Wait(0.5)]
    assert bar.on_timeout(at=4.0) == [Forget(("agent", 2)),
                                      Respawn(("agent", 2), (6.0, 0.0), 0.0), Wait(60.0)]
    bar.on_alive(("agent", 2))
    out = bar.on_alive(("agent", 0))
    assert out[0] == Advance(round_of(0, 1))


def test_a_process_lost_before_the_run_began_is_only_awaited():
    bar = barrier(timeouts=Timeouts(startup_s=5.0))
    bar.start()
    bar.on_alive(("agent", 1))
    assert bar.on_lost(("agent", 1), at=0.0) == [] and bar.events.lost == []
    assert bar.on_timeout(at=5.0) == [End("timed out after 5.0 s waiting for processes: "
                                          "agent [0, 1, 2], target [0, 1]")]


def test_drop_policy_goes_on_without_the_lost_agent():
    bar = barrier(scenario(policy="drop"))
    ready(bar)
    target_pos(bar, round_of(0, 0), 0)
    bar.on_lost(("agent", 1), at=0.0)
    out = bar.on_timeout(at=0.5)
    assert out[0] == Forget(("agent", 1)) and not any(isinstance(a, Respawn) for a in out)
    assert bar.events.dropped == [{"process": "agent:1", "step": 0}]
    assert sends(out)[0] == (round_of(0, 1), ("target", 0), "StepPrepare", 0)
    assert [a.msg.live for a in out if isinstance(a, Send)] == [(0, 2), (0, 2)]
    out = target_pos(bar, round_of(0, 1), 0)
    assert [d for _, d, kind, _ in sends(out) if kind == "StepStart"] == [("agent", 0),
                                                                        ("agent", 2)]


def test_drop_policy_ends_when_every_agent_is_lost():
    bar = barrier(scenario(policy="drop"))
    ready(bar)
    for i in range(3):
        bar.on_lost(("agent", i), at=0.0)
    assert bar.on_timeout(at=0.5)[-1] == End("every agent is lost")


def test_respawn_policy_without_a_launcher_ends_the_run():
    bar = barrier(can_respawn=False)
    ready(bar)
    bar.on_lost(("agent", 2), at=0.0)
    out = bar.on_timeout(at=0.5)
    assert out == [Forget(("agent", 2)),
                   End("agent 2 was lost and this supervisor cannot respawn it")]


def test_a_step_that_keeps_failing_ends_the_run_after_max_attempts():
    bar = barrier(scenario(max_attempts=2))
    ready(bar)
    bar.on_lost(("agent", 0), at=0.0)
    bar.on_timeout(at=0.5)
    bar.on_alive(("agent", 0))
    assert bar.round == round_of(0, 1)
    bar.on_lost(("agent", 0), at=1.0)
    assert bar.on_timeout(at=1.5)[-1] == End("step 0 failed 2 times")


def test_a_resumed_run_starts_at_its_first_step_from_the_given_positions():
    pos = {0: (1.0, 1.0), 1: (2.0, 1.0), 2: (3.0, 1.0)}
    bar = barrier(first_step=2, positions=pos, headings={0: 0.5, 1: 0.0, 2: 0.0})
    out = ready(bar)
    assert sends(out) == [(round_of(2, 0), t, "StepPrepare", 2) for t in TARGETS]
    bar.on_lost(("agent", 0), at=0.0)
    assert bar.on_timeout(at=1.0)[1] == Respawn(("agent", 0), (1.0, 1.0), 0.5)
    assert bar.status() == "step 2 attempt 0 (round 2000): waiting for processes"


@pytest.mark.parametrize("method, agents", [("importance", [0, 2]), ("boundaries", [])])
def test_a_target_answers_step_prepare_in_its_round(method, agents):
    sc = scenario(method=method)
    tp = TargetProtocol.from_scenario(sc, 1)
    out = tp.handle(SUP, 4001, m.StepPrepare(4, (0, 2)))
    o = target_positions(sc, 4)[1]
    assert out == [Send(SUP, m.TargetPos(4, 1, o), 4001),
                   *[Send(("agent", j), m.TargetPos(4, 1, o), 4001) for j in agents]]


def test_a_target_ignores_anything_else():
    tp = TargetProtocol.from_scenario(scenario(), 0)
    assert tp.handle(("agent", 0), 0, m.StepPrepare(0, ())) == []
    assert tp.handle(SUP, 0, m.Stop(0, "x")) == []
    assert tp.counters["unexpected"] == 2
    with pytest.raises(ValueError, match="no target 2"):
        TargetProtocol.from_scenario(scenario(), 2)
