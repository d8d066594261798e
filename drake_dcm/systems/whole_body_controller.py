"""WholeBodyController: a floating-base inverse-dynamics QP (DAQP), every ``params.period``.

Drake's InverseDynamicsController rejects floating-base robots, so this system
writes the QP itself. Decision variables ``y = [vdot (nv), f (24)]``:
generalized accelerations and world-frame forces at the 4 contact corners of
each foot (left corners 0..3 then right corners 0..3, 3 components each; the
corners of the robot description's sole rectangle, or of
``WbcParams.contact_half_size``, a limited contact patch centred under the sole). The
actuator efforts (actuator order == the description's ``joint_names``: left leg, right
leg, torso, arms) are eliminated: the actuation matrix B is a selection,
so ``tau = B^T (M vdot + h - Jc^T f)`` exactly and only the 6 floating-base rows
of the dynamics remain as constraints. Per contact mode (double / left /
right support) a reduced problem holds only the stance feet's forces.

Hard constraints
  * floating-base dynamics  ``M vdot + C(q, v) = tau_g + B tau + sum_i Jc_i^T f_i - D v``
    (``D``: joint viscous damping of the model; base rows only, see above);
  * stance feet do not accelerate: ``J_foot vdot + Jdot_foot v = -k_stance J_foot v``
    (6 rows per stance foot, sole frame);
  * 4-sided friction pyramids ``|f_x|, |f_y| <= mu f_z`` at every corner;
  * ``f_min <= f_z <= f_max`` on stance corners, ``f = 0`` on swing corners;
  * ``|tau| <= effort limit`` of the leg and torso actuators (linear in y); the
    arms' limits are applied by clipping (``all_joint_limits``: every actuator's in
    the QP).
  * swing-leg joint limits as acceleration bounds that stop each joint at its
    position limit within ``joint_limit_horizon`` T:
    ``2 (q_min - q - T v) / T^2 <= vdot_j <= 2 (q_max - q - T v) / T^2``;
    while the swing foot's target rises, the knee is bent at least ``swing_knee_min``
    (its q_min, or its q_max for a knee that flexes negative; horizon
    ``swing_knee_horizon``): at the straight-knee singularity bending the
    knee moves the foot back, not up, so the QP kept a straight trailing knee at its
    stop and the foot was dragged forward instead of lifted. With ``all_joint_limits``
    every joint has these rows at all times (stance legs, torso, arms): a robot whose
    ankles or arms reach their stops while walking.

Costs (weighted least squares, see :class:`WbcParams`)
  * linear momentum rate: ``sum f / m + g = a_com_cmd``, with
    ``a_com_cmd = desired_com_acc + kp_com (desired_com - c) + kd_com (desired_com_vel - cdot)``;
  * centroidal angular-momentum rate about the CoM (world), tracking the
    planned momentum: the whole-body side of the paper's eq. 7, where the MPC's
    Hdot moves the CMP off the CoP by ``[Hdot_y, -Hdot_x] / (m (g + zdd))``; the
    contact wrench about the CoM is made that Hdot:
    ``sum (p_i - c) x f_i = Hdot_cmd = desired_hdot + k_ang_momentum (desired_h - L)``,
    ``L`` the measured centroidal angular momentum. The MPC plans H_x, H_y only:
    the controller subdiagram feeds ``desired_h = (H_x, H_y, 0)``, so x, y track
    the plan and z is damped towards 0 (``Hdot_z = desired_hdot_z - k L_z``); with
    ``desired_h`` zero (or unconnected) this is the plain damping
    ``desired_hdot - k_ang_momentum L``. (The task is exact under the dynamics
    constraint: gravity acts at the CoM, so the contact wrench is the whole rate
    of centroidal momentum; pydrake 1.51 does not expose a centroidal momentum
    matrix, and none is needed this way);
  * swing foot position / orientation PD (targets from ``swing_foot_target``,
    flat sole with yaw ``heading``);
  * pelvis and torso orientation upright (yaw ``heading``), PD;
  * joint posture PD towards the standing posture of the desired CoM height
    (a table of the robot's standing postures, :meth:`Robot.standing_posture`,
    interpolated);
  * small regularisation of vdot, f and tau.

Input ports (all vector-valued)
  ``plant_state``        (nq + nv) q, v of the MultibodyPlant.
  ``desired_com``        (3) world.
  ``desired_com_vel``    (3) world.
  ``desired_com_acc``    (3) world feed-forward (e.g. the
                         :class:`~drake_dcm.systems.dcm_tracking_law.DcmTrackingLaw`'s).
  ``desired_hdot``       (3) centroidal angular-momentum rate about the CoM, world
                         [N m] (feed-forward of the momentum-rate task).
  ``desired_h``          (3) planned centroidal angular momentum about the CoM,
                         world [N m s], tracked with gain ``k_ang_momentum``
                         (e.g. the MPC's (H_x, H_y) with z = 0). Optional: left
                         unconnected it is zero (momentum damped towards 0).
  ``contact_schedule``   (2) 1.0 if the left / right foot is a stance foot.
  ``swing_foot_target``  (12) left sole pos (3), vel (3), right sole pos (3),
                         vel (3), world; used for the foot that is not in stance
                         (feed-forward acceleration zero).
  ``contact_patches``    (8) optional: per foot [x_lo, y_lo, x_hi, y_hi] of the
                         rectangle that rests on its surface, in the sole frame (a foot
                         partly on a stepping stone); the stance forces act at its
                         corners. Unconnected: the sole's (or ``contact_half_size``'s).

Output ports (held in discrete state, updated every ``params.period``)
  ``joint_torques``    (nu) actuator efforts, actuator order.
  ``contact_forces``   (24) QP corner forces (world), left 0..3 then right 0..3.
  ``status``           (:data:`STATUS_SIZE`) [solve_ok (1/0), solve_time_s,
                       failure_count, solve_cpu_time_s, iterations]: wall-clock and
                       thread CPU time of the last tick's solve, OSQP iterations.
  ``desired_joint_state`` (2 nu) [q_des, v_des], actuator order: the joints' motion
                       under the solved vdot half a period ahead, for a robot-side
                       joint servo (:class:`~drake_dcm.systems.joint_servo.JointServo`,
                       the command's desired position and velocity).

Solvers (``params.backend``)
  * ``daqp`` (default): DAQP, a dual active-set method for dense QPs, on the contact
    mode's reduced problem, solved exactly from scratch at every tick (about 60 us for
    the 50 variables and 72 rows of double support, against OSQP's matrix update,
    refactorisation and ADMM iterations); a solve DAQP reports as failed goes to OSQP
    as below before the fallback.
  * ``osqp``: persistent OSQP problems, values updated in place, warm-started.
  * ``drake``: Drake's OsqpSolver on a MathematicalProgram of the full problem (tests).

State (all in the Context, so that a cloned Context branches the run exactly)
  * the outputs above (one discrete group);
  * the warm start (a second discrete group, :class:`WbcWarmStart`): the last
    successful solution and, per contact mode, the dual of its last successful
    solve (DAQP's multipliers or OSQP's). OSQP starts from them (primal: the last
    solution, dual: the mode's) with its step ``params.rho``, which OSQP adapts within
    that solve only: OSQP adapts rho every ``adaptive_rho_interval`` iterations, more
    than most warm-started solves take, so a rho carried over would keep a value
    adapted once at a poor start. DAQP does not use them.

Per tick Drake computes the plant's quantities at the state (mass matrix, bias forces,
the feet's, pelvis' and torso's Jacobians and bias accelerations) and the compiled kernels
of :mod:`~drake_dcm.systems.wbc_qp_kernel` write the QP's values from them in place; the
constructor solves once at the model's default state, so that the kernels are compiled (or
loaded from their cache) before the first tick.

The OSQP workspaces (one per contact mode: sparsity pattern, KKT factorisation), the
internal plant context and the QP's matrices are caches and scratch space: a solve
writes the workspace's data, rho and iterates from its inputs and the warm start, so
its result depends only on the Context.

On a failed QP or a non-finite input/solution the controller counts a failure
and outputs gravity compensation with joint damping
``tau = -B^T tau_g(q) - fallback_damping * v_joints`` (clipped to the effort
limits); a non-finite plant state gives zero torques. No NaN ever leaves.
"""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from pydrake.math import RotationMatrix
from pydrake.multibody.tree import JacobianWrtVariable, MultibodyForces
from pydrake.solvers import MathematicalProgram, OsqpSolver, SolverOptions
from pydrake.systems.framework import LeafSystem

from drake_dcm.config.wbc import WbcParams
from drake_dcm.robots import load_robot

N_CORNERS = 4
N_FEET = 2
NF = 3 * N_CORNERS * N_FEET
#: contact modes (left stance, right stance) indexed 2 left + right: flight, right
#: support, left support, double support
N_MODES = 4
#: the ``status`` output: [solve_ok, solve_time_s, failure_count, solve_cpu_time_s,
#: iterations] (readers of the first three: the LCM controller-status encoder)
STATUS_SIZE = 5
# an actuator without an effort limit in the model gets this one [N m]: large enough
# never to bind, finite so that the QP rows stay well scaled
_NO_EFFORT_LIMIT = 1e4


@dataclasses.dataclass
class WbcSolution:
    """One QP result (also the fallback): ``ok`` False means the fallback was used.
    ``warm``: the warm start after this solve (the next solve's)."""
    ok: bool
    tau: np.ndarray
    forces: np.ndarray
    vdot: np.ndarray
    solve_time: float
    cpu_time: float = 0.0              # thread CPU time of the solve [s] (not preempted time)
    iterations: int = 0                # OSQP iterations (0: no QP solved)
    warm: "WbcWarmStart | None" = None


@dataclasses.dataclass
class WbcWarmStart:
    """The QP's warm start, as the WholeBodyController keeps it in its Context.

    ``x`` (ny): the last successful solution [vdot, f] (physical units); ``dual``
    (N_MODES, m): each contact mode's constraint multipliers from its last
    successful solve, on the rows of the full problem (zero on the rows the mode
    does not hold, and before the mode's first solve)."""
    x: np.ndarray
    dual: np.ndarray

    def copy(self) -> "WbcWarmStart":
        return WbcWarmStart(self.x.copy(), self.dual.copy())


def _mode_index(mode) -> int:
    return 2 * int(bool(mode[0])) + int(bool(mode[1]))


def _patch_corners(patch) -> np.ndarray:
    """3x4 corners of a sole-frame rectangle [x_lo, y_lo, x_hi, y_hi], in the order of
    :meth:`Robot.contact_points`."""
    xl, yl, xh, yh = (float(v) for v in patch)
    return np.array([[xh, xh, xl, xl], [yh, yl, yh, yl], [0.0, 0.0, 0.0, 0.0]])


class WholeBodyController(LeafSystem):
    """Floating-base inverse-dynamics QP realising the MPC's CoM and centroidal
    Hdot (the paper's eq. 7 CMP) on the multibody robot; the module docstring has
    the QP and the port layouts.

    .. pydrake_system::

        name: WholeBodyController
        input_ports:
        - plant_state
        - desired_com
        - desired_com_vel
        - desired_com_acc
        - desired_hdot
        - desired_h (optional)
        - contact_schedule
        - swing_foot_target
        - contact_patches (optional)
        output_ports:
        - joint_torques
        - contact_forces
        - status
        - desired_joint_state

    Args:
      plant: finalized MultibodyPlant with the robot (an internal context is
        used; the plant is not modified).
      mu: friction coefficient of the friction pyramids.
      params: :class:`WbcParams`.
      robot: the :class:`~drake_dcm.robots.robot.Robot` in ``plant`` (its sole
        frames and rectangle, base and torso bodies, leg joints and knee, standing
        posture); None: the shipped humanoid.
      terrain: uneven terrain: the posture follows the desired CoM height above the
        stance soles (their mean height) instead of above z = 0.
    """

    def __init__(self, plant, mu: float = 0.7, params: WbcParams | None = None, robot=None,
                 terrain: bool = False):
        super().__init__()
        # imported here: numba and its LLVM are loaded by the processes that build a WBC only
        from drake_dcm.systems import wbc_qp_kernel
        self._kernel = wbc_qp_kernel
        self._terrain = bool(terrain)
        self._p = params if params is not None else WbcParams()
        self._robot = robot = robot if robot is not None else load_robot()
        self._mu = float(mu)
        self._plant = plant
        self._ctx = plant.CreateDefaultContext()
        self.nq, self.nv = plant.num_positions(), plant.num_velocities()
        self.nu = plant.num_actuators()
        self._B = plant.MakeActuationMatrix()
        self._mass = plant.CalcTotalMass(self._ctx)
        self._g = np.asarray(plant.gravity_field().gravity_vector())
        self._world = plant.world_frame()
        self._feet = robot.sole_frames(plant)
        self._corners = robot.contact_points(self._p.contact_half_size or None)
        self._pelvis = robot.base_body(plant).body_frame()
        self._torso = robot.torso_body(plant).body_frame()
        self._base_q = robot.base_body(plant).floating_positions_start()
        # joint velocity indices / effort limits, actuator order
        self._v_act = np.zeros(self.nu, dtype=int)
        self._effort = np.zeros(self.nu)
        for k, idx in enumerate(plant.GetJointActuatorIndices()):
            act = plant.get_joint_actuator(idx)
            self._v_act[k] = act.joint().velocity_start()
            lim = act.effort_limit()
            self._effort[k] = lim if np.isfinite(lim) else _NO_EFFORT_LIMIT
        # scratch: the force elements' (gravity's) and the joints' damping forces
        self._forces = MultibodyForces(plant)
        self._zero_nv = np.zeros(self.nv)
        self._q_act = np.array([plant.get_joint_actuator(i).joint().position_start()
                                for i in plant.GetJointActuatorIndices()])
        # the leg joints (left leg then right, hip to ankle): q, v index, limits
        self._n_leg = nl = robot.n_leg
        legs = [plant.GetJointByName(n) for leg in robot.leg_joints for n in leg]
        # (all_joint_limits: the torso and arm joints' rows follow the legs')
        self._all_limits = bool(self._p.all_joint_limits)
        self._n_upper_lim = len(robot.upper_joints) if self._all_limits else 0
        if self._all_limits:
            legs += [plant.GetJointByName(n) for n in robot.upper_joints]
        self._lim_q = np.array([j.position_start() for j in legs])
        self._lim_v = np.array([j.velocity_start() for j in legs])
        self._q_lo = np.array([j.position_lower_limits()[0] for j in legs])
        self._q_hi = np.array([j.position_upper_limits()[0] for j in legs])
        self._knee = [nl * i + robot.knee_index for i in range(N_FEET)]
        self._knee_flexion = robot.knee_flexion
        # nominal posture (actuator order)
        tmp = plant.CreateDefaultContext()
        robot.standing_posture(plant, tmp, com_height=self._p.nominal_com_height)
        self.q_nominal = plant.GetPositions(tmp)[self._q_act]
        # table of stances over CoM heights for the posture reference
        hs, qs = [], []
        if self._p.posture_follows_height:
            P = self._p
            # half a step past the top so that it is in the table
            for hgt in np.arange(P.posture_min_height,
                                 P.posture_max_height + 0.5 * P.posture_height_step,
                                 P.posture_height_step):
                try:
                    robot.standing_posture(plant, tmp, com_height=float(hgt))
                except ValueError:    # the table is the heights the robot stands at
                    if hs:
                        break
                    continue
                hs.append(float(hgt))
                qs.append(plant.GetPositions(tmp)[self._q_act])
        self._posture_h = np.array(hs) if hs else np.array([self._p.nominal_com_height])
        self._posture_q = np.array(qs) if qs else self.q_nominal[None]
        hs = self._posture_h
        self._posture_grid = None if len(hs) == 1 or not self._p.posture_follows_height \
            else (float(hs[0]), float(hs[-1]), float(hs[1] - hs[0]), len(hs))
        self._build_program()
        self._setup_tasks()
        self._setup_osqp()
        # one solve at the model's default state: the kernels are compiled (or loaded from
        # their cache) now rather than at the first tick; its result is dropped
        self.solve(plant.GetPositionsAndVelocities(self._ctx),
                   plant.CalcCenterOfMassPositionInWorld(self._ctx), self._zero3,
                   self._zero3, self._zero3, np.ones(N_FEET), np.zeros(12))

        nx = self.nq + self.nv
        self._state_port = self.DeclareVectorInputPort("plant_state", nx)
        self._com_port = self.DeclareVectorInputPort("desired_com", 3)
        self._comv_port = self.DeclareVectorInputPort("desired_com_vel", 3)
        self._coma_port = self.DeclareVectorInputPort("desired_com_acc", 3)
        self._hdot_port = self.DeclareVectorInputPort("desired_hdot", 3)
        self._h_port = self.DeclareVectorInputPort("desired_h", 3)
        self._sched_port = self.DeclareVectorInputPort("contact_schedule", 2)
        self._swing_port = self.DeclareVectorInputPort("swing_foot_target", 12)
        self._patch_port = self.DeclareVectorInputPort("contact_patches", 2 * N_CORNERS)
        # discrete state: the outputs [tau (nu), forces (24), status, q_des (nu),
        # v_des (nu)], and the warm start
        self._ns = self.nu + NF + STATUS_SIZE + 2 * self.nu
        self._xd = self.DeclareDiscreteState(self._ns)
        self._xw = self.DeclareDiscreteState(self._warm_to_vector(self.initial_warm_start()))
        self.DeclarePeriodicDiscreteUpdateEvent(self._p.period, 0.0, self._discrete_update)
        nu = self.nu
        self.DeclareVectorOutputPort(
            "joint_torques", nu,
            lambda c, o: o.SetFromVector(c.get_discrete_state(self._xd).value()[:nu]),
            prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort(
            "contact_forces", NF,
            lambda c, o: o.SetFromVector(
                c.get_discrete_state(self._xd).value()[nu:nu + NF]),
            prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort(
            "status", STATUS_SIZE,
            lambda c, o: o.SetFromVector(
                c.get_discrete_state(self._xd).value()[nu + NF:nu + NF + STATUS_SIZE]),
            prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort(
            "desired_joint_state", 2 * nu,
            lambda c, o: o.SetFromVector(
                c.get_discrete_state(self._xd).value()[nu + NF + STATUS_SIZE:]),
            prerequisites_of_calc={self.xd_ticket()})

    # ------------------------------------------------------------------ QP
    def _build_program(self):
        nv, nu = self.nv, self.nu
        # tau is eliminated: B is a selection matrix (one actuator per joint dof,
        # no floating-base rows), so tau = B^T (M vdot - Jc^T f + h) exactly
        B = self._B
        assert np.allclose(B.T @ B, np.eye(nu)), "actuation matrix is not a selection"
        self._base_rows = np.flatnonzero(~np.any(np.abs(B) > 0, axis=1))
        self._nb = len(self._base_rows)
        self._S = B.T.copy()
        self._ny = nv + NF
        self._nx = self._ny + nu       # size of the full [vdot, f, tau] (reported)
        self._iv, self._if, self._it = 0, nv, nv + NF
        ny = self._ny
        mu = self._mu
        A_fr = np.zeros((4 * N_CORNERS * N_FEET, ny))
        r = 0
        for k in range(N_CORNERS * N_FEET):
            for a in ([1, 0, -mu], [-1, 0, -mu], [0, 1, -mu], [0, -1, -mu]):
                A_fr[r, nv + 3 * k: nv + 3 * k + 3] = a
                r += 1
        self._A_fr = A_fr
        self._n_fr = A_fr.shape[0]
        # actuators with a torque-limit row: legs and torso (the arms' limits are far from
        # what balance needs and are applied by clipping only), or all (all_joint_limits)
        limited = set(self._robot.limited_joints)
        self._tau_rows = np.arange(nu) if self._all_limits else np.array(
            [k for k, i in enumerate(self._plant.GetJointActuatorIndices())
             if self._plant.get_joint_actuator(i).joint().name() in limited], dtype=int)
        self._v_tau = self._v_act[self._tau_rows]
        ntr = len(self._tau_rows)
        self._fz_cols = nv + 2 + 3 * np.arange(N_CORNERS * N_FEET)
        # constraint rows: base dynamics (nb), stance (12), friction (32),
        # torque limits (ntr), normal-force bounds (8; with the pyramids they bound
        # all force components, f = 0 on a swing foot)
        self._r_base = slice(0, self._nb)
        self._r_st = slice(self._nb, self._nb + 6 * N_FEET)
        k = self._nb + 6 * N_FEET
        self._r_fr = slice(k, k + self._n_fr)
        k += self._n_fr
        self._r_tau = slice(k, k + ntr)
        k += ntr
        self._r_fb = slice(k, k + NF)
        k += NF
        # joint position limits of the swing leg (n_leg rows per leg, left then right;
        # all_joint_limits: then the torso's and the arms')
        nl = self._n_leg
        n_lim = nl * N_FEET + self._n_upper_lim
        self._r_lim = slice(k, k + n_lim)
        self._m = k + n_lim
        self._A_full = np.zeros((self._m, ny))
        self._A_full[self._r_fr] = A_fr
        self._A_full[self._r_fb, nv:] = np.eye(NF)
        self._A_full[self._r_lim.start + np.arange(n_lim), self._lim_v] = 1.0
        # the bounds l, u as the rows of one array (a block of both is one operation)
        inf = self._kernel.INF
        self._lu_full = np.array([np.full(self._m, -inf), np.full(self._m, inf)])
        self._l_full, self._u_full = self._lu_full
        self._u_full[self._r_fr] = 0.0

    # ------------------------------------------------------------ warm start
    def initial_warm_start(self) -> WbcWarmStart:
        """The warm start of a fresh Context: zero solution and duals."""
        return WbcWarmStart(np.zeros(self._ny), np.zeros((N_MODES, self._m)))

    def _warm_to_vector(self, w: WbcWarmStart) -> np.ndarray:
        return np.concatenate([w.x, w.dual.ravel()])

    def _warm_from_vector(self, z) -> WbcWarmStart:
        z = np.asarray(z)
        ny = self._ny
        return WbcWarmStart(z[:ny].copy(), z[ny:].reshape(N_MODES, self._m).copy())

    def warm_start(self, context) -> WbcWarmStart:
        """The warm start held in ``context`` (this system's)."""
        return self._warm_from_vector(context.get_discrete_state(self._xw).value())

    def _fallback(self, q, v, t0, c0, warm):
        p = self._plant
        tau = np.zeros(self.nu)
        # the base quaternion far from unit norm: q is no pose to compensate at
        b = self._base_q
        if np.all(np.isfinite(q)) and np.all(np.isfinite(v)) and \
                np.linalg.norm(q[b:b + 4]) > 0.5:
            p.SetPositions(self._ctx, q)
            p.SetVelocities(self._ctx, v)
            tau_g = p.CalcGravityGeneralizedForces(self._ctx)
            tau = -self._B.T @ tau_g - self._p.fallback_damping * v[self._v_act]
            tau = np.clip(tau, -self._effort, self._effort)
        return WbcSolution(False, tau, np.zeros(NF), np.zeros(self.nv),
                           time.perf_counter() - t0, time.thread_time() - c0, 0, warm)

    def posture_reference(self, com_height: float) -> np.ndarray:
        """Nominal joint posture (actuator order) for a CoM height (interpolated
        in the table of the robot's standing postures)."""
        grid = self._posture_grid
        if grid is None:
            return self.q_nominal
        # uniform grid of heights (its first, last and step as floats)
        h0, h1, dh, n = grid
        x = (min(max(float(com_height), h0), h1) - h0) / dh
        i = min(int(x), n - 2)
        a = x - i
        qs = self._posture_q
        return (1.0 - a) * qs[i] + a * qs[i + 1]

    def solve(self, x_plant, com_des, com_vel_des, com_acc_des, hdot_des,
              contact_schedule, swing_target, h_des=None,
              warm: WbcWarmStart | None = None, patches=None) -> WbcSolution:
        """Solve one QP for the given plant state and task inputs. ``h_des`` (3):
        the planned centroidal angular momentum (the ``desired_h`` port); None: zero,
        i.e. the angular momentum is damped towards 0. ``warm``: the warm start
        (None: :meth:`initial_warm_start`); the result's ``warm`` is the next one.
        ``patches`` (8): the ``contact_patches`` input (None: the sole's corners)."""
        t0 = time.perf_counter()
        c0 = time.thread_time()
        warm = self.initial_warm_start() if warm is None else warm
        x_plant = np.asarray(x_plant, dtype=float)
        q, v = x_plant[:self.nq], x_plant[self.nq:]
        kb = self._kbuf
        tb = kb["tasks"]    # rows 3-7: the desired CoM, velocity, acceleration, Hdot, H
        tb[3], tb[4], tb[5], tb[6] = com_des, com_vel_des, com_acc_des, hdot_des
        tb[7] = 0.0 if h_des is None else h_des
        contact_schedule = np.asarray(contact_schedule, float)
        swing_target = np.ascontiguousarray(swing_target, dtype=float)
        if not np.isfinite(np.concatenate([x_plant, tb[3:].ravel(), contact_schedule,
                                           swing_target])).all():
            return self._fallback(q, v, t0, c0, warm)
        p = self._plant
        ctx = self._ctx
        p.SetPositionsAndVelocities(ctx, x_plant)
        nv = self.nv
        W = self._world
        kV = JacobianWrtVariable.kV

        M = p.CalcMassMatrix(ctx)
        # h = C(q, v) v - tau_g + D v in one call: the inverse dynamics at zero acceleration
        # under the force elements (gravity) and the joints' damping
        p.CalcForceElementsContribution(ctx, self._forces)
        h = p.CalcInverseDynamics(ctx, self._zero_nv, self._forces)
        c = p.CalcCenterOfMassPositionInWorld(ctx)
        cd = p.CalcCenterOfMassTranslationalVelocityInWorld(ctx)
        L = p.CalcSpatialMomentumInWorldAboutPoint(ctx, c).rotational()

        cs0, cs1 = contact_schedule.tolist()
        stance = (cs0 > 0.5, cs1 > 0.5)
        # what the plant computes at this state, for the kernel
        Jf, bias, R_frames = kb["Jf"], kb["bias"], kb["R"]
        z_st = []
        for i, frame in enumerate(self._feet):
            Jf[i] = p.CalcJacobianSpatialVelocity(ctx, kV, frame, self._zero3, W, W)
            bias[i] = p.CalcBiasSpatialAcceleration(ctx, kV, frame, self._zero3, W,
                                                    W).get_coeffs()
            if stance[i]:     # a swing foot's forces are zero (and not OSQP variables)
                corners = self._corners if patches is None else \
                    _patch_corners(patches[4 * i:4 * i + 4])
                kb["Jc"][i] = p.CalcJacobianTranslationalVelocity(ctx, kV, frame, corners,
                                                                  W, W)
                kb["pc"][i] = p.CalcPointsPositions(ctx, frame, corners, W)
                if self._terrain:
                    z_st.append(frame.CalcPoseInWorld(ctx).translation()[2])
            else:
                X = frame.CalcPoseInWorld(ctx)
                kb["Xp"][i] = X.translation()
                R_frames[i] = X.rotation().matrix()
        # upright pelvis and torso: orientation errors (and angular Jacobians, biases)
        for o, frame in enumerate((self._pelvis, self._torso)):
            R_frames[2 + o] = frame.CalcRotationMatrixInWorld(ctx).matrix()
            if o == 1 or not self._pelvis_is_base:
                kb["Jw_o"][o] = p.CalcJacobianAngularVelocity(ctx, kV, frame, W, W)
                kb["bias_o"][o] = p.CalcBiasSpatialAcceleration(
                    ctx, kV, frame, self._zero3, W, W).rotational()
        # posture reference
        z_ref = tb[3, 2]
        if self._terrain:     # the standing postures are tabled over the height above the feet
            z_ref = z_ref - (float(np.mean(z_st)) if z_st else 0.0)
        md = None if self._osqp is None else (self._modes.get(stance) or self._mode(stance))
        tb[0], tb[1], tb[2] = c, cd, L
        kb["stance"][:] = stance
        self._kernel.fill(M, h, q, v, tb, swing_target, self.posture_reference(z_ref),
                           kb["stance"], Jf, bias, kb["Jc"], kb["pc"], kb["Xp"], R_frames,
                           self._R_head, kb["Jw_o"], kb["bias_o"], *self._kernel_data)
        if md is not None:      # the contact mode's reduced problem, scaled variables
            self._kernel.reduce(kb["Q"], kb["lin"], self._A_full, self._lu_full, md["vi"],
                                 md["rid"], md["d"], md["H"], md["q"], md["Ad"], md["lud"])
        A, l, u, Q, lin = self._A_full, self._l_full, self._u_full, kb["Q"], kb["lin"]
        if self._osqp is not None:
            sol = None
            if self._daqp is not None:
                sol, iters, warm = self._solve_daqp(md, warm)
            if sol is None:     # (DAQP failed: OSQP, warm-started, before the fallback)
                sol, iters, warm = self._solve_osqp(md, stance, warm)
        else:
            sol, iters, warm = self._solve_drake(Q, lin, A, l, u, warm)
        if sol is None or not np.isfinite(sol).all():
            out = self._fallback(q, v, t0, c0, warm)
            out.iterations = iters
            return out
        warm.x = sol
        tau = np.empty(self.nu)
        self._kernel.torques(self._stack, self._n_task, h, self._v_act_i, sol,
                              self._effort, tau)
        return WbcSolution(True, tau, sol[nv:], sol[:nv], time.perf_counter() - t0,
                           time.thread_time() - c0, iters, warm)

    def _solve_drake(self, Q, lin, A, l, u, warm):
        """Drake's OsqpSolver on the full problem, from the last solution (it sets
        OSQP up at every solve: rho and duals are not carried)."""
        if self._prog is None:
            prog = MathematicalProgram()
            self._y = prog.NewContinuousVariables(self._ny, "y")
            self._lin_con = prog.AddLinearConstraint(A, np.full(self._m, -1.0),
                                                     np.full(self._m, 1.0), self._y)
            self._cost = prog.AddQuadraticCost(np.eye(self._ny), np.zeros(self._ny), self._y,
                                               is_convex=True)
            self._prog = prog
            self._solver = OsqpSolver()
            self._options = SolverOptions()
            sid = self._solver.solver_id()
            self._options.SetOption(sid, "eps_abs", self._p.eps)
            self._options.SetOption(sid, "eps_rel", self._p.eps)
            self._options.SetOption(sid, "max_iter", int(self._p.max_iter))
            self._options.SetOption(sid, "polishing", 1)
            self._options.SetOption(sid, "verbose", 0)
        self._lin_con.evaluator().UpdateCoefficients(A, l, u)
        self._cost.evaluator().UpdateCoefficients(0.5 * (Q + Q.T), lin)
        result = self._solver.Solve(self._prog, warm.x, self._options)
        iters = int(result.get_solver_details().iter)
        return (result.GetSolution(self._y) if result.is_success() else None), iters, \
            warm.copy()

    # ---------------------------------------------------------- OSQP direct
    def _setup_tasks(self):
        nv, nu, ny = self.nv, self.nu, self._ny
        P = self._p
        sizes = [3, 3, 12, 3, 3, nu]      # lin, h, swing (2 x 6), pelvis, torso, posture
        rows, k = [], 0
        for n in sizes:
            rows.append(slice(k, k + n))
            k += n
        r_lin, r_h, r_sw, r_pel, r_tor, r_pos = rows
        # the task rows and the dynamics rows [M, -Jc^T] in one array: with the rows
        # scaled by the square roots of their weights, G, the cost is G^T G
        self._stack = np.zeros((k + nv, ny))
        self._G = np.zeros((k + nv, ny))
        self._A_task, self._A_dyn = self._stack[:k], self._stack[k:]
        self._b_stack = np.zeros(k + nv)
        self._b_task = self._b_stack[:k]
        self._w_task = np.zeros(k)
        self._sqrt_w = np.zeros(k + nv)
        self._sqrt_w[k + self._v_act] = math.sqrt(2.0 * P.w_tau)
        self._A_lin_f = np.tile(np.eye(3), (1, NF // 3)) / self._mass
        # constant task rows and weights
        self._A_task[r_lin, nv:] = self._A_lin_f
        self._w_task[r_lin] = P.w_com
        self._w_task[r_h] = P.w_hdot
        self._w_task[r_pel] = P.w_pelvis
        self._w_task[r_tor] = P.w_torso
        self._A_task[r_pos.start + np.arange(nu), self._v_act] = 1.0
        self._w_task[r_pos] = P.w_posture
        self._reg = 2.0 * np.concatenate([np.full(nv, P.w_vdot), np.full(NF, P.w_force)])
        self._R_head = np.ascontiguousarray(RotationMatrix.MakeZRotation(P.heading).matrix())
        self._zero3 = np.zeros(3)
        # is the pelvis the floating base with v[0:3] its world angular velocity?
        tmp = self._plant.CreateDefaultContext()
        rng = np.random.default_rng(0)
        self._plant.SetVelocities(tmp, rng.standard_normal(nv))
        Jw = self._plant.CalcJacobianAngularVelocity(tmp, JacobianWrtVariable.kV, self._pelvis,
                                                     self._world, self._world)
        ref = np.zeros((3, nv))
        ref[:, :3] = np.eye(3)
        self._pelvis_is_base = bool(np.allclose(Jw, ref))
        if self._pelvis_is_base:
            self._A_task[r_pel, :3] = np.eye(3)
        self._force_cols = [np.arange(nv + 12 * i, nv + 12 * i + 12) for i in range(N_FEET)]
        lo = np.tile([-P.max_normal_force, -P.max_normal_force, P.min_normal_force], N_CORNERS)
        hi = np.full(12, P.max_normal_force)
        self._f_lo, self._f_hi = lo, hi
        self._f_lohi = np.array([lo, hi])
        self._effort_tr = self._effort[self._tau_rows]
        self._effort_lohi = np.array([-self._effort_tr, self._effort_tr])
        self._q_lohi = np.array([self._q_lo, self._q_hi])
        self._w_swing = np.array([P.w_swing_pos] * 3 + [P.w_swing_rot] * 3)
        # the kernel's constant arguments (wbc_qp_kernel.fill after the workspace)
        K = self._kernel
        gains = np.zeros(K.N_GAINS)
        for i, name in ((K.STANCE_DAMPING, "stance_damping"), (K.KP_SWING, "kp_swing"),
                        (K.KD_SWING, "kd_swing"), (K.KP_SWING_ROT, "kp_swing_rot"),
                        (K.KD_SWING_ROT, "kd_swing_rot"), (K.KP_COM, "kp_com"),
                        (K.KD_COM, "kd_com"), (K.K_ANG_MOMENTUM, "k_ang_momentum"),
                        (K.KP_PELVIS, "kp_pelvis"), (K.KD_PELVIS, "kd_pelvis"),
                        (K.KP_TORSO, "kp_torso"), (K.KD_TORSO, "kd_torso"),
                        (K.KP_POSTURE, "kp_posture"), (K.KD_POSTURE, "kd_posture"),
                        (K.LIMIT_HORIZON, "joint_limit_horizon"),
                        (K.KNEE_MIN, "swing_knee_min"), (K.KNEE_HORIZON, "swing_knee_horizon")):
            gains[i] = float(getattr(P, name))
        layout = np.zeros(K.N_LAYOUT, dtype=np.int64)
        layout[[K.NT, K.R_LIN, K.R_H, K.R_SW, K.R_PEL, K.R_TOR, K.R_POS]] = \
            [k] + [r.start for r in rows]
        layout[[K.R_BASE, K.R_ST, K.R_TAU, K.R_FB, K.R_LIM]] = \
            [r.start for r in (self._r_base, self._r_st, self._r_tau, self._r_fb, self._r_lim)]
        layout[K.N_LIM] = self._r_lim.stop - self._r_lim.start
        layout[K.N_LEG] = self._n_leg
        layout[K.PELVIS_IS_BASE] = self._pelvis_is_base
        layout[K.ALL_LIMITS] = self._all_limits
        layout[K.KNEE_FLEXION] = 1 if self._knee_flexion > 0 else -1
        ints = [np.ascontiguousarray(a, dtype=np.int64) for a in (
            self._q_act, self._v_act, self._base_rows, self._tau_rows, self._lim_q,
            self._lim_v, self._knee)]
        self._n_task, self._v_act_i = k, ints[1]
        self._kernel_data = (gains, layout, *ints, self._f_lohi, self._effort_lohi,
                             self._q_lohi, self._w_swing, self._g, self._reg,
                             self._stack, self._b_stack, self._w_task, self._sqrt_w, self._G)
        self._prog = None
        # what the plant computes at a state (per foot: the sole's spatial Jacobian and
        # bias acceleration, the corners' Jacobian and positions, the sole position; the
        # orientation errors of the feet, pelvis and torso; the pelvis' and the torso's
        # angular Jacobians and bias accelerations), and the cost
        self._kbuf = dict(Jf=np.zeros((N_FEET, 6, nv)), bias=np.zeros((N_FEET, 6)),
                          Jc=np.zeros((N_FEET, 12, nv)), pc=np.zeros((N_FEET, 3, N_CORNERS)),
                          Xp=np.zeros((N_FEET, 3)), R=np.zeros((4, 3, 3)),
                          Jw_o=np.zeros((2, 3, nv)), bias_o=np.zeros((2, 3)),
                          Q=np.zeros((ny, ny)), lin=np.zeros(ny), tasks=np.zeros((8, 3)),
                          stance=np.zeros(N_FEET, dtype=np.int64))
        self._kernel_data += (self._kbuf["Q"], self._kbuf["lin"], self._A_full,
                              self._lu_full)

    def _setup_osqp(self):
        """Persistent OSQP problems with fixed sparsity patterns (``osqp`` package):
        per tick only the values are updated and no setup is repeated (unless
        ``params.scaling`` > 0, see :meth:`_solve_osqp`). One problem
        per contact mode (double / left / right support), holding only the forces
        of the stance feet (a swing foot's forces are zero and dropped, with their
        stance, friction and bound rows), each set up at its first solve. Variables
        y = [vdot, f]; rows of A: base dynamics (6), stance (6 per stance foot),
        friction pyramids (16 per stance foot), torque limits (legs, torso), force
        bounds (12 per stance foot), joint limits (6 per swing leg).

        The problems are caches: a solve overwrites a problem's data, sets its rho
        and its primal and dual iterates from the warm start (OSQP's z is then
        ``A x``), so nothing of an earlier solve carries over but what the Context
        holds."""
        self._osqp = self._daqp = None
        if self._p.backend == "drake":
            return
        try:
            import osqp
            import scipy.sparse as sp
        except ImportError:           # fall back to Drake's OsqpSolver
            return
        if self._p.backend == "daqp":
            import daqp
            self._daqp = daqp
        nv, ny = self.nv, self._ny
        pat = np.zeros((self._m, ny), dtype=bool)
        pat[self._r_base] = True
        pat[self._r_st, :nv] = True
        pat[self._r_fr] = self._A_fr != 0
        pat[self._r_tau] = True
        pat[self._r_fb] = self._A_full[self._r_fb] != 0
        pat[self._r_lim] = self._A_full[self._r_lim] != 0
        self._pattern = pat
        self._osqp_mod, self._sp = osqp, sp
        self._osqp_ok = osqp.SolverStatus.OSQP_SOLVED
        self._osqp = {}
        self._modes = {}
        # variable scaling: forces in units of the weight shared by 8 corners
        self._dscale = np.ones(ny)
        self._dscale[nv:] = self._mass * float(np.linalg.norm(self._g)) / (N_CORNERS * N_FEET)

    def _mode(self, mode):
        """Index data of the reduced problem of a contact mode (cached)."""
        md = self._modes.get(mode)
        if md is not None:
            return md
        nv = self.nv
        vi = [np.arange(nv)]
        ri = [np.arange(self._r_base.start, self._r_base.stop)]
        for i in range(N_FEET):
            if mode[i]:
                vi.append(nv + 12 * i + np.arange(12))
                ri.append(self._r_st.start + 6 * i + np.arange(6))
        for i in range(N_FEET):
            if mode[i]:
                ri.append(self._r_fr.start + 16 * i + np.arange(16))
        ri.append(np.arange(self._r_tau.start, self._r_tau.stop))
        for i in range(N_FEET):
            if mode[i]:
                ri.append(self._r_fb.start + 12 * i + np.arange(12))
        nl = self._n_leg
        for i in range(N_FEET):
            if not mode[i] or self._all_limits:
                ri.append(self._r_lim.start + nl * i + np.arange(nl))
        if self._n_upper_lim:
            ri.append(self._r_lim.start + nl * N_FEET + np.arange(self._n_upper_lim))
        vi, ri = np.concatenate(vi), np.concatenate(ri)
        pat = self._pattern[np.ix_(ri, vi)]
        n, m = len(vi), len(ri)
        cols, rows = np.nonzero(pat.T)          # CSC order: column-major nonzeros
        iu, ju = np.triu_indices(n)
        order = np.lexsort((iu, ju))
        pr, pc = iu[order], ju[order]
        sp = self._sp
        Pm = sp.csc_matrix((np.ones(len(pr)), (pr, pc)), shape=(n, n))
        Am = sp.csc_matrix((np.ones(len(rows)), (rows, cols)), shape=(m, n))
        assert np.array_equal(Pm.indices, pr) and np.array_equal(Am.indices, rows)
        d = self._dscale[vi]
        ny = self._ny
        P_flat, A_flat = vi[pr] * ny + vi[pc], ri[rows] * ny + vi[cols]
        # index and scale arrays, and the values of the reduced problem (q and DAQP's
        # bounds lud written by _assemble, OSQP's Px, Ax, l, u by _solve_osqp)
        # DAQP's rows: without the bounds on the tangential forces, which the friction
        # pyramids and the normal-force bound imply while mu <= 1 (a redundant row costs
        # DAQP as much as any other)
        tangential = self._r_fb.start + np.flatnonzero(np.arange(NF) % 3 != 2)
        rid = ri[~np.isin(ri, tangential)] if self._mu <= 1.0 else ri
        md = dict(k=_mode_index(mode), rho_adapted=False, vi=vi, ri=ri, d=d, Pm=Pm, Am=Am,
                  P_flat=P_flat, A_flat=A_flat, dPP=d[pr] * d[pc], dA=d[cols],
                  # the dense cost and rows (DAQP), written by wbc_qp_kernel.reduce
                  rid=rid, H=np.zeros((n, n)), Ad=np.zeros((len(rid), n)),
                  # DAQP's row kinds: 5 an equality (the base dynamics, the stance feet), 0
                  # two-sided bounds
                  sense=np.where(rid < self._r_st.stop, 5, 0).astype(np.intc),
                  Px=np.zeros(len(P_flat)), Ax=np.zeros(len(A_flat)), q=np.zeros(n),
                  lu=np.zeros((2, m)), lud=np.zeros((2, len(rid))))
        md["l"], md["u"] = md["lu"]
        self._modes[mode] = md
        return md

    def _osqp_setup(self, md, Px, Ax, q, l, u, rho):
        """The OSQP extension object of one contact mode's problem."""
        P = self._p
        Pm = md["Pm"].copy()
        Pm.data = np.array(Px, dtype=float)
        Am = md["Am"].copy()
        Am.data = np.array(Ax, dtype=float)
        kw = dict(verbose=False, eps_abs=P.eps, eps_rel=P.eps, max_iter=int(P.max_iter),
                  polishing=bool(P.polish), warm_starting=True, adaptive_rho=bool(P.adaptive_rho),
                  rho=float(rho), scaling=int(P.scaling))
        if P.adaptive_rho and P.adaptive_rho_interval > 0:
            kw["adaptive_rho_interval"] = int(P.adaptive_rho_interval)
        if P.check_termination > 0:
            kw["check_termination"] = int(P.check_termination)
        solver = self._osqp_mod.OSQP()
        solver.setup(Pm, q, Am, l, u, **kw)
        # the extension object directly: the wrapper's per-call checks and result
        # namespace cost more than the vector update itself, and only it reports the
        # adapted rho
        return solver._solver

    def _solve_osqp(self, md, mode, warm):
        """Solve the reduced problem of ``mode`` (its values, ``md``'s Px, Ax, q, l, u,
        written by :meth:`_assemble`) from ``warm``. Returns (solution [vdot, f] or None,
        iterations, the warm start after the solve)."""
        k = md["k"]
        vi, ri, d = md["vi"], md["ri"], md["d"]
        Px, Ax, q, l, u = md["Px"], md["Ax"], md["q"], md["l"], md["u"]
        np.multiply(self._kbuf["Q"].ravel()[md["P_flat"]], md["dPP"], out=Px)
        np.multiply(self._A_full.ravel()[md["A_flat"]], md["dA"], out=Ax)
        np.take(self._lu_full, ri, axis=1, out=md["lu"])
        rho = float(self._p.rho)
        ext = self._osqp.get(mode)
        if ext is None or self._p.scaling > 0:
            # (with Ruiz scaling, OSQP rescales an updated problem from its previous
            # cost vector: a kept problem would carry its history, so it is set up anew)
            ext = self._osqp[mode] = self._osqp_setup(md, Px, Ax, q, l, u, rho)
        else:
            if md["rho_adapted"]:    # the last solve adapted it
                ext.update_rho(rho)
            ext.update_data_vec(q=q, l=l, u=u)
            ext.update_data_mat(P_x=Px, P_i=None, A_x=Ax, A_i=None)
        ext.warm_start(warm.x[vi] / d, warm.dual[k, ri])
        ext.solve()
        info = ext.info
        # (OSQP adapts rho only by a factor of at least adaptive_rho_tolerance: a solve
        # with a rho update ends with another rho than it started with)
        md["rho_adapted"] = info.rho_updates > 0
        iters = info.iter
        out = warm.copy()
        out.dual[k] = 0.0
        sol = ext.solution
        x, dual = sol.x, sol.y
        if info.status_val != self._osqp_ok or not (np.isfinite(x).all()
                                                    and np.isfinite(dual).all()):
            # a failed solve's iterates are no start: this mode's dual restarts at zero
            return None, iters, out
        out.dual[k, ri] = dual
        y = np.zeros(self._ny)
        y[vi] = x * d
        return y, iters, out

    def _solve_daqp(self, md, warm):
        """Solve the reduced problem of a contact mode with DAQP, a dual active-set
        method for dense QPs (Arnstroem, Bemporad & Axehill 2022, IEEE TAC 67(8)):
        exactly, from scratch (the Cholesky factor of the cost and the active set are
        this tick's alone; the warm start is not used). The dense problem is the one the
        OSQP problems hold (scaled variables, ``_mode``). Returns (solution [vdot, f] or
        None, iterations, the warm start after the solve: the solution and, as this
        mode's dual, DAQP's multipliers, which have OSQP's sign convention)."""
        vi, d = md["vi"], md["d"]
        H, Ad = md["H"], md["Ad"]
        l, u = md["lud"]
        # (DAQP reads an array's memory as contiguous whatever its strides: every
        # argument is a contiguous array)
        x, _, flag, info = self._daqp.solve(H, md["q"], Ad, u, l, md["sense"],
                                            iter_limit=int(self._p.max_iter))
        iters = int(info["iterations"])
        lam = np.asarray(info["lam"])
        if flag < 1 or not (np.isfinite(x).all() and np.isfinite(lam).all()):
            return None, iters, warm
        out = warm.copy()
        k = md["k"]
        out.dual[k] = 0.0
        out.dual[k, md["rid"]] = lam
        y = np.zeros(self._ny)
        y[vi] = x * d
        return y, iters, out

    # ------------------------------------------------------------ system
    def _discrete_update(self, context, discrete_state):
        failures = context.get_discrete_state(self._xd).value()[self.nu + NF + 2]
        x_plant = self._state_port.Eval(context)
        sol = self.solve(x_plant, self._com_port.Eval(context),
                         self._comv_port.Eval(context), self._coma_port.Eval(context),
                         self._hdot_port.Eval(context), self._sched_port.Eval(context),
                         self._swing_port.Eval(context),
                         self._h_port.Eval(context) if self._h_port.HasValue(context)
                         else None, warm=self.warm_start(context),
                         patches=self._patch_port.Eval(context)
                         if self._patch_port.HasValue(context) else None)
        if not sol.ok:
            failures += 1.0
        out = np.concatenate([sol.tau, sol.forces,
                              [1.0 if sol.ok else 0.0, sol.solve_time, failures,
                               sol.cpu_time, float(sol.iterations)],
                              self._joint_targets(x_plant, sol)])
        discrete_state.get_mutable_vector(self._xd).SetFromVector(out)
        discrete_state.get_mutable_vector(self._xw).SetFromVector(self._warm_to_vector(sol.warm))

    def _joint_targets(self, x_plant, sol: WbcSolution) -> np.ndarray:
        """[q_des, v_des] (actuator order): the joints' motion under the solution's vdot
        half a period ahead, ``v_des = v + vdot T/2``, ``q_des = q + v T/2 + vdot T^2/8``
        (T = ``params.period``), around which a robot's joint servo (the command's
        stiffness and damping) acts while it holds the torques between ticks: the servo's
        velocity term averages to zero over the period when the joints move as solved.
        The fallback (vdot 0): the measured joints and zero velocity, so that the servo
        damps. A non-finite joint state: zeros (the servo's torque on a joint whose
        measured state is not finite is 0, see
        :func:`~drake_dcm.systems.joint_servo.servo_torque`)."""
        x_plant = np.asarray(x_plant, dtype=float)
        q, v = x_plant[:self.nq][self._q_act], x_plant[self.nq:][self._v_act]
        if not (np.isfinite(q).all() and np.isfinite(v).all()):
            return np.zeros(2 * self.nu)
        if not sol.ok:
            return np.concatenate([q, np.zeros(self.nu)])
        h = 0.5 * self._p.period
        a = sol.vdot[self._v_act]
        return np.concatenate([q + h * v + 0.5 * h * h * a, v + h * a])

    def plant(self):
        return self._plant

    def contact_points(self) -> np.ndarray:
        """3x4: the contact points of the QP forces in a sole frame."""
        return self._corners.copy()

    def params(self) -> WbcParams:
        return self._p
