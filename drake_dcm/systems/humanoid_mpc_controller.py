"""HumanoidMpcController: the MPC with its landed footholds pinned to the measured feet."""
from __future__ import annotations

import numpy as np

from drake_dcm.mpc.tick import MpcTick
from drake_dcm.systems.dcm_mpc_controller import DcmMpcController


class HumanoidMpcController(DcmMpcController):
    """DcmMpcController with the landed footholds pinned to where the feet landed.

    Extra input ``feet_measured`` (6: left, right sole centres). At the first MPC
    tick at or after each footstep's touchdown the tick's foothold of that step
    (the MPC's fixed foothold from then on) is set to the measured sole position,
    so the CoP plan uses the real foot. ``landed`` keeps (t, planned, measured).
    """

    def __init__(self, tick: MpcTick):
        super().__init__(tick)
        self._feet = self.DeclareVectorInputPort("feet_measured", 6)
        self.landed: dict[int, tuple] = {}
        self.commanded: dict[int, np.ndarray] = {}
        self.cop_clamps = 0

    def _update(self, context, discrete_state):
        t = context.get_time()
        plan = self.tick.plan
        feet = np.asarray(self._feet.Eval(context)).reshape(2, 3)
        for j in range(plan.n_steps):
            if j in self.landed or t < plan.touchdown[j] - 1e-9:
                if t < plan.touchdown[j] - 1e-9:
                    self.commanded[j] = self.tick.footholds[2 + j].copy()
                continue
            side = 0 if plan.sides[2 + j] == "left" else 1
            if np.all(np.isfinite(feet[side])):
                self.landed[j] = (t, self.commanded.get(j, self.tick.footholds[2 + j]).copy(),
                                  feet[side, :2].copy())
                self.tick.set_landed_footstep(j, feet[side, :2])
        self._clamp_cop_memory(t)
        super()._update(context, discrete_state)

    def _clamp_cop_memory(self, t, margin: float = 1e-3):
        """Keep the MPC's own CoP state inside the support box of this tick and the
        next one. Pinning a landed foot to its measured position moves the support
        box by the landing error (~1 cm), and a CoP state left outside it makes the
        MPC infeasible from then on (its memory is then propagated from the stale
        plan, which stays outside)."""
        tick = self.tick
        if tick.memory is None:
            return
        plan = tick.plan
        t1 = t + float(tick.builder.Tk[0])
        lo0, hi0 = plan.support_box(t, tick.footholds)
        lo1, hi1 = plan.support_box(t1, tick.footholds)
        lo, hi = np.maximum(lo0, lo1) + margin, np.minimum(hi0, hi1) - margin
        bad = lo > hi
        lo[bad], hi[bad] = lo1[bad] + margin, hi1[bad] - margin
        mem = tick.memory
        before = mem[:, 1].copy()
        mem[:, 1] = np.clip(mem[:, 1], lo, hi)
        if np.any(np.abs(mem[:, 1] - before) > 1e-9):
            self.cop_clamps += 1
