"""``divergence_m``: how far a best-effort run has drifted from the reliable run.

With ``faults.delivery = "best-effort"`` the robots act on what they received, so the run differs
from the one with every message delivered.  The recorder simulates that reliable run alongside
(the centralised simulator on the same scenario with ``faults.delivery = "reliable"``: the
reference the distributed reliable run equals) and reports, per step k, the mean over the agents
of both runs of |p_i(k) − p_i^reliable(k)| [m].  With reliable delivery there is nothing to
compare: the column is ``nan``.  A resumed run replays the reference from step 0 (one
centralised step per step, cheap next to a distributed step).
"""

from __future__ import annotations

import dataclasses
import math

from covtrack.common.centralized import State, initial_state, simulate_step
from covtrack.common.control.lloyd import Params
from covtrack.common.scenario.schema import Scenario


class Divergence:
    """Call with each step record, in step order (steps may be skipped, never go back)."""

    def __init__(self, sc: Scenario):
        self.on = sc.faults.delivery == "best-effort"
        if self.on:
            self.sc = dataclasses.replace(sc, faults=dataclasses.replace(sc.faults,
                                                                         delivery="reliable"))
            self.params = Params.from_scenario(self.sc)
            self.state: State = initial_state(self.sc)

    def __call__(self, record: dict) -> float:
        if not self.on:
            return math.nan
        k = int(record["step"])
        if k < self.state.step:  # not in order: start the reference again
            self.state = initial_state(self.sc)
        while self.state.step < k:
            _, self.state = simulate_step(self.sc, self.params, self.state)
        ref = self.state.positions
        gaps = [math.dist(a["pos"], ref[a["id"]]) for a in record["agents"] if a["id"] in ref]
        return sum(gaps) / len(gaps) if gaps else math.nan
