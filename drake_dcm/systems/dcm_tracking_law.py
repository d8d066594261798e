"""DcmTrackingLaw: the DCM tracking law between the MPC and the whole-body controller."""
from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from drake_dcm.model.height import HeightPlan
from drake_dcm.systems.whole_body_controller import dcm_tracking_com_acc


class DcmTrackingLaw(LeafSystem):
    """Englsberger 2015 DCM tracking on the MPC's DCM and CMP, plus the height plan.

    Inputs ``com_state`` (6), ``desired_dcm`` (3), ``desired_cmp`` (2).
    Outputs ``desired_com`` (3), ``desired_com_vel`` (3), ``desired_com_acc`` (3),
    ``cmp_command`` (3): x, y follow the measured CoM (the DCM law is the only
    horizontal feedback, through the acceleration), z follows the height plan
    (the WBC's CoM PD acts on z only). The MPC's desired DCM (for the end of
    its tick) is propagated back to the current time with the DCM dynamics
    ``xi_des(t) = cmp + (xi_{k+1} - cmp) exp(-omega (t_{k+1} - t))``.
    """

    def __init__(self, height: HeightPlan, mpc_period: float, k_dcm: float = 3.0):
        super().__init__()
        self.h, self.T, self.k = height, float(mpc_period), float(k_dcm)
        self._cs = self.DeclareVectorInputPort("com_state", 6)
        self._dcm = self.DeclareVectorInputPort("desired_dcm", 3)
        self._cmp = self.DeclareVectorInputPort("desired_cmp", 2)
        # the four outputs come from one evaluation (time and the three inputs)
        self._entry = self.DeclareCacheEntry(
            "dcm tracking law", ValueProducer(allocate=lambda: AbstractValue.Make(()),
                                              calc=self._calc_law))
        for name, i in (("desired_com", 0), ("desired_com_vel", 1), ("desired_com_acc", 2),
                        ("cmp_command", 3)):
            self.DeclareVectorOutputPort(
                name, 3, lambda c, o, i=i: o.SetFromVector(self._entry.Eval(c)[i]),
                prerequisites_of_calc={self._entry.ticket()})

    def law(self, context):
        """(desired_com, desired_com_vel, desired_com_acc, cmp_command) at ``context``."""
        return self._entry.Eval(context)

    def _calc_law(self, context, value):
        value.set_value(self._law(context.get_time(), np.asarray(self._cs.Eval(context)),
                                  np.asarray(self._cmp.Eval(context)),
                                  np.asarray(self._dcm.Eval(context))))

    def _law(self, t, x, cmp, xi1):
        c, cd = x[:3], x[3:]
        h = self.h
        w = float(h.omega(t))
        lam2 = float(h.stiffness(t))
        t_next = (np.floor(t / self.T + 1e-6) + 1.0) * self.T
        xi = xi1.copy()
        xi[:2] = cmp + (xi1[:2] - cmp) * np.exp(-w * (t_next - t))
        _, cmp_cmd = dcm_tracking_com_acc(c, cd, w, xi, cmp, self.k)
        acc = np.zeros(3)
        acc[:2] = lam2 * (c[:2] - cmp_cmd[:2])
        acc[2] = float(h.zdd(t))
        com_des = np.array([c[0], c[1], float(h.z(t))])
        vel_des = np.array([cd[0], cd[1], float(h.zd(t))])
        out = (com_des, vel_des, acc, cmp_cmd)
        if not np.isfinite(np.concatenate(out)).all():
            z = np.zeros(3)
            return (np.nan_to_num(com_des), z, z, z)
        return out
