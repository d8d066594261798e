"""DcmTrackingLaw: the DCM tracking law between the MPC and the whole-body controller."""
from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from drake_dcm.model.height import HeightPlan


def dcm_tracking_com_acc(com, com_vel, omega, dcm_des, cmp_des, k_dcm,
                         com_z_des=None, com_zd_des=0.0, com_zdd_des=0.0,
                         kp_z=100.0, kd_z=20.0):
    """CoM acceleration from Englsberger et al. 2015 DCM tracking.

    xi = c + cdot / omega (the paper's eq. 2); commanded CMP
    ``r_cmp = cmp_des + k_dcm (xi - xi_des)`` (x, y) and
    ``cddot_xy = omega^2 (c - r_cmp)_xy``. The vertical channel is a
    PD: ``cddot_z = com_zdd_des + kp_z (com_z_des - c_z) + kd_z (com_zd_des - cdot_z)``
    (``com_z_des`` None: current height, i.e. only velocity damping).
    Returns (com_acc (3), cmp_cmd (3: x, y and cmp_des z)).
    """
    c = np.asarray(com, dtype=float)
    cd = np.asarray(com_vel, dtype=float)
    xi = c + cd / omega
    xi_des = np.asarray(dcm_des, dtype=float)
    r_des = np.asarray(cmp_des, dtype=float)
    cmp_cmd = np.zeros(3)
    cmp_cmd[:len(r_des)] = r_des
    cmp_cmd[:2] = r_des[:2] + k_dcm * (xi[:2] - xi_des[:2])
    acc = np.zeros(3)
    acc[:2] = omega ** 2 * (c[:2] - cmp_cmd[:2])
    z_des = c[2] if com_z_des is None else com_z_des
    acc[2] = com_zdd_des + kp_z * (z_des - c[2]) + kd_z * (com_zd_des - cd[2])
    return acc, cmp_cmd


class DcmTrackingLaw(LeafSystem):
    """Englsberger 2015 DCM tracking on the MPC's DCM and CMP, plus the height plan.

    .. pydrake_system::

        name: DcmTrackingLaw
        input_ports:
        - com_state
        - desired_dcm
        - desired_cmp
        output_ports:
        - desired_com
        - desired_com_vel
        - desired_com_acc
        - cmp_command

    Inputs ``com_state`` (6: c, cdot), ``desired_dcm`` (3: the MPC's DCM for the end
    of its tick), ``desired_cmp`` (2). The MPC's desired DCM is propagated back to
    the current time with the horizontal DCM dynamics (eq. 4, omega held over the
    tick: ``xi_dot = omega (xi - cmp)``)
    ``xi_des(t) = cmp + (xi_{k+1} - cmp) exp(-omega (t_{k+1} - t))``, then

        cmp_command = cmp_des + k (xi - xi_des),  xi = c + cdot / omega (eq. 2),
        cddot_xy    = lambda^2 (c - cmp_command)_xy,  lambda^2 = omega^2 - omega_dot
                      = (g + zdd) / (z - z_ground) (eq. 5),

    so a DCM ahead of the plan moves the CMP ahead of it, which pushes the DCM
    back: the DCM error decays at the rate ``(k - 1) omega``.
    Outputs ``desired_com`` (3), ``desired_com_vel`` (3): x, y the measured CoM
    (the law is the only horizontal feedback, through the acceleration), z the
    height plan (the WBC's CoM PD acts on z only); ``desired_com_acc`` (3: cddot_xy
    and the plan's zdd); ``cmp_command`` (3: x, y and 0). Non-finite inputs give
    zero velocity, acceleration and CMP, and zero for a non-finite CoM entry.

    Args:
      height: the CoM height plan (omega(t), lambda^2(t), z(t)).
      mpc_period: the MPC's tick [s] (``t_{k+1}``, the time its DCM is for).
      k_dcm: the gain k (``humanoid.dcm_gain``).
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
        # the end of the current tick (the 1e-6 keeps a tick's own time in that tick)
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
            return (np.where(np.isfinite(com_des), com_des, 0.0), z, z, z)
        return out
