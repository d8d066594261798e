"""The whole-body QP's per-tick assembly, compiled (numba).

:class:`~drake_dcm.systems.whole_body_controller.WholeBodyController` computes the
plant's quantities at the state (mass matrix, bias forces, the feet's, pelvis' and
torso's Jacobians and bias accelerations) in Drake; these kernels turn them and the task
inputs into the QP's values in place (the module docstring of the controller has the QP;
its Hdot rows are the whole-body side of the paper's eq. 7, the CMP the MPC plans):

* :func:`fill` -- the task rows ``A_task y ~ b_task`` with their weights, the dynamics
  rows ``A_dyn = [M, -Jc^T]`` (``A_dyn y + h = B tau``), the constraint rows ``A`` with
  bounds ``lu``, and the cost ``Q = G^T G + diag(reg)``, ``lin = -G^T (sqrt_w b)`` with
  ``G`` the stacked rows scaled by ``sqrt(2 w)``;
* :func:`reduce` -- a contact mode's dense reduced problem in scaled variables (the one
  DAQP solves and whose cost vector and bounds OSQP takes);
* :func:`torques` -- the actuator efforts of a solution.

As numpy the same steps are some eighty calls per tick on small arrays, whose overhead,
not their arithmetic, is the cost. The kernels are compiled at first use and cached
beside this file (``cache=True``), so a later process loads them in a fraction of a
second.

Layouts are integer arrays indexed by the constants below (numba folds a module's
globals into the compiled code as constants).
"""
import math

import numpy as np
from numba import njit

# gains: indices into the float array ``gains``
STANCE_DAMPING, KP_SWING, KD_SWING, KP_SWING_ROT, KD_SWING_ROT = 0, 1, 2, 3, 4
KP_COM, KD_COM, K_ANG_MOMENTUM = 5, 6, 7
KP_PELVIS, KD_PELVIS, KP_TORSO, KD_TORSO, KP_POSTURE, KD_POSTURE = 8, 9, 10, 11, 12, 13
LIMIT_HORIZON, KNEE_MIN, KNEE_HORIZON = 14, 15, 16
N_GAINS = 17
# layout: indices into the int array ``layout`` (row offsets and flags)
NT, R_LIN, R_H, R_SW, R_PEL, R_TOR, R_POS = 0, 1, 2, 3, 4, 5, 6
R_BASE, R_ST, R_TAU, R_FB, R_LIM, N_LIM, N_LEG = 7, 8, 9, 10, 11, 12, 13
PELVIS_IS_BASE, ALL_LIMITS, KNEE_FLEXION = 14, 15, 16
N_LAYOUT = 17
# "no bound" (OSQP and DAQP take +-1e30 as infinite)
INF = 1e30


@njit(cache=True)
def rotation_error(R_des, R, out):
    """Write the world-frame rotation vector taking ``R`` to ``R_des`` into ``out``: the
    log map of ``E = R_des R^T``, angle in [0, pi]."""
    E = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            E[a, b] = R_des[a, 0] * R[b, 0] + R_des[a, 1] * R[b, 1] + R_des[a, 2] * R[b, 2]
    w0, w1, w2 = E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]
    cos = 0.5 * (E[0, 0] + E[1, 1] + E[2, 2] - 1.0)
    sin = 0.5 * math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    if sin < 1e-6 and cos > 0.0:    # small angle: the first-order log map (sin ~ angle)
        out[0], out[1], out[2] = 0.5 * w0, 0.5 * w1, 0.5 * w2
    elif cos < -0.99:
        # near pi the antisymmetric part vanishes: the axis k from the symmetric part,
        # (E + E^T) / 2 = cos I + (1 - cos) k k^T, its largest column, signed along w
        j = 0
        for a in range(1, 3):
            if E[a, a] > E[j, j]:
                j = a
        k = np.empty(3)
        for a in range(3):
            k[a] = (0.5 * (E[a, j] + E[j, a]) - (cos if a == j else 0.0)) / (1.0 - cos)
        n = math.sqrt(k[j])
        sign = 1.0 if k[0] * w0 + k[1] * w1 + k[2] * w2 >= 0.0 else -1.0
        angle = math.atan2(sin, cos)
        for a in range(3):
            out[a] = sign * angle * k[a] / n
    else:
        s = 0.5 * math.atan2(sin, cos) / sin
        out[0], out[1], out[2] = s * w0, s * w1, s * w2


@njit(cache=True)
def fill(M, h, q, v, tasks, swing_target, q_ref, stance, Jf, bias, Jc, pc, Xp, R_frames,
         R_head, Jw_o, bias_o, gains, layout, q_act, v_act, base_rows, tau_rows, lim_q, lim_v,
         knee, f_lohi, effort_lohi, q_lohi, w_swing, grav, reg,
         stack, b_stack, w_task, sqrt_w, G, Q, lin, A, lu):
    """Write one tick's QP into the workspace (``stack`` .. ``lu``).

    ``tasks`` (8, 3): the CoM c, its velocity, the centroidal angular momentum L (the
    plant's), the desired CoM, velocity, acceleration, Hdot and H. ``stance`` (2): 1
    for a stance foot. Per foot ``i``: ``Jf[i]`` the sole's spatial Jacobian (angular
    rows first), ``bias[i]`` its bias acceleration, ``Jc[i]`` (12, nv) its corners'
    translational Jacobian and ``pc[i]`` (3, 4) their positions (stance), ``Xp[i]``
    the sole's position (swing). ``R_frames`` (4, 3, 3): the orientations of the swing
    feet, the pelvis and the torso, which the PD tasks turn upright at yaw ``R_head``;
    ``Jw_o``, ``bias_o``: the pelvis' and torso's angular Jacobians and bias
    accelerations."""
    nv = M.shape[0]
    nt = layout[NT]
    r_lin, r_h, r_sw = layout[R_LIN], layout[R_H], layout[R_SW]
    r_pel, r_tor, r_pos = layout[R_PEL], layout[R_TOR], layout[R_POS]
    r_st, r_fb, r_lim = layout[R_ST], layout[R_FB], layout[R_LIM]
    ny = stack.shape[1]
    c, cd, L = tasks[0], tasks[1], tasks[2]
    com_des, com_vel_des, com_acc_des = tasks[3], tasks[4], tasks[5]
    hdot_des, h_des = tasks[6], tasks[7]
    e_rot = np.zeros((4, 3))
    for o in range(4):
        if o >= 2 or stance[o] == 0:
            rotation_error(R_head, R_frames[o], e_rot[o])
    # feet's spatial velocities
    Vf = np.zeros((2, 6))
    for i in range(2):
        for r in range(6):
            s = 0.0
            for j in range(nv):
                s += Jf[i, r, j] * v[j]
            Vf[i, r] = s
    # dynamics [M, -Jc^T] y + h = B tau (a swing foot's forces are zero)
    for r in range(nv):
        for j in range(nv):
            stack[nt + r, j] = M[r, j]
    for i in range(2):
        fc, rs, rb, sw = nv + 12 * i, r_st + 6 * i, r_fb + 12 * i, r_sw + 6 * i
        if stance[i] > 0:
            for r in range(nv):
                for k in range(12):
                    stack[nt + r, fc + k] = -Jc[i, k, r]
            # Hdot rows: (p_k - c) x f_k, the skew matrix of each corner's offset
            for k in range(4):
                rx, ry, rz = pc[i, 0, k] - c[0], pc[i, 1, k] - c[1], pc[i, 2, k] - c[2]
                col = fc + 3 * k
                stack[r_h, col], stack[r_h, col + 1], stack[r_h, col + 2] = 0.0, -rz, ry
                stack[r_h + 1, col], stack[r_h + 1, col + 1], stack[r_h + 1, col + 2] = \
                    rz, 0.0, -rx
                stack[r_h + 2, col], stack[r_h + 2, col + 1], stack[r_h + 2, col + 2] = \
                    -ry, rx, 0.0
            # the sole does not accelerate (the stance damping pulls its velocity to 0)
            for r in range(6):
                for j in range(nv):
                    A[rs + r, j] = Jf[i, r, j]
                val = -bias[i, r] - gains[STANCE_DAMPING] * Vf[i, r]
                lu[0, rs + r] = val
                lu[1, rs + r] = val
            for k in range(12):
                lu[0, rb + k] = f_lohi[0, k]
                lu[1, rb + k] = f_lohi[1, k]
            for r in range(6):
                for j in range(ny):
                    stack[sw + r, j] = 0.0
                b_stack[sw + r] = 0.0
                w_task[sw + r] = 0.0
        else:
            for r in range(nv):
                for k in range(12):
                    stack[nt + r, fc + k] = 0.0
            for r in range(3):
                for k in range(12):
                    stack[r_h + r, fc + k] = 0.0
            for r in range(6):
                for j in range(nv):
                    A[rs + r, j] = 0.0
                lu[0, rs + r] = 0.0
                lu[1, rs + r] = 0.0
            for k in range(12):
                lu[0, rb + k] = 0.0
                lu[1, rb + k] = 0.0
            # swing foot: PD on the target, linear rows first, then angular
            t0 = 6 * i
            for a in range(3):
                a_lin = gains[KP_SWING] * (swing_target[t0 + a] - Xp[i, a]) \
                    + gains[KD_SWING] * (swing_target[t0 + 3 + a] - Vf[i, 3 + a])
                a_ang = gains[KP_SWING_ROT] * e_rot[i, a] - gains[KD_SWING_ROT] * Vf[i, a]
                for j in range(nv):
                    stack[sw + a, j] = Jf[i, 3 + a, j]
                    stack[sw + 3 + a, j] = Jf[i, a, j]
                b_stack[sw + a] = a_lin - bias[i, 3 + a]
                b_stack[sw + 3 + a] = a_ang - bias[i, a]
            for r in range(6):
                w_task[sw + r] = w_swing[r]
    # centroidal tasks; Hdot_cmd = Hdot_des + k (H_des - H) tracks the planned momentum
    for a in range(3):
        b_stack[r_lin + a] = com_acc_des[a] + gains[KP_COM] * (com_des[a] - c[a]) \
            + gains[KD_COM] * (com_vel_des[a] - cd[a]) - grav[a]
        b_stack[r_h + a] = hdot_des[a] + gains[K_ANG_MOMENTUM] * (h_des[a] - L[a])
    # upright pelvis and torso (a floating-base pelvis: angular velocity v[0:3], no
    # bias, its task rows the constant [I 0] set up once)
    for o in range(2):
        r0 = r_pel if o == 0 else r_tor
        kp = gains[KP_PELVIS] if o == 0 else gains[KP_TORSO]
        kd = gains[KD_PELVIS] if o == 0 else gains[KD_TORSO]
        for a in range(3):
            if o == 0 and layout[PELVIS_IS_BASE] > 0:
                b_stack[r0 + a] = kp * e_rot[2, a] - kd * v[a]
                continue
            s = 0.0
            for j in range(nv):
                stack[r0 + a, j] = Jw_o[o, a, j]
                s += Jw_o[o, a, j] * v[j]
            b_stack[r0 + a] = kp * e_rot[2 + o, a] - kd * s - bias_o[o, a]
    for k in range(q_act.shape[0]):
        b_stack[r_pos + k] = gains[KP_POSTURE] * (q_ref[k] - q[q_act[k]]) \
            - gains[KD_POSTURE] * v[v_act[k]]
    # the cost: G = diag(sqrt(2 w)) [A_task; A_dyn], Q = G^T G + diag(reg),
    # lin = -G^T (sqrt(2 w) [b_task; -h])
    for r in range(nt):
        sqrt_w[r] = math.sqrt(2.0 * w_task[r])
    for r in range(nv):
        b_stack[nt + r] = -h[r]
    sb = np.empty(stack.shape[0])
    for r in range(stack.shape[0]):
        for j in range(ny):
            G[r, j] = stack[r, j] * sqrt_w[r]
        sb[r] = sqrt_w[r] * b_stack[r]
    Q[:, :] = np.dot(G.T, G)
    lin[:] = -np.dot(G.T, sb)
    for j in range(ny):
        Q[j, j] += reg[j]
    # base dynamics and torque limits (tau = A_dyn[v_act] y + h[v_act])
    r_base, r_tau = layout[R_BASE], layout[R_TAU]
    for k in range(base_rows.shape[0]):
        for j in range(ny):
            A[r_base + k, j] = stack[nt + base_rows[k], j]
        lu[0, r_base + k] = -h[base_rows[k]]
        lu[1, r_base + k] = -h[base_rows[k]]
    for k in range(tau_rows.shape[0]):
        rv = v_act[tau_rows[k]]
        for j in range(ny):
            A[r_tau + k, j] = stack[nt + rv, j]
        lu[0, r_tau + k] = effort_lohi[0, k] - h[rv]
        lu[1, r_tau + k] = effort_lohi[1, k] - h[rv]
    # swing-leg joint limits: the acceleration that stops at the limit within T
    T = gains[LIMIT_HORIZON]
    n_lim, nl, all_limits = layout[N_LIM], layout[N_LEG], layout[ALL_LIMITS] > 0
    for k in range(n_lim):
        if T > 0.0:
            qv = q[lim_q[k]] + T * v[lim_v[k]]
            lu[0, r_lim + k] = 2.0 * (q_lohi[0, k] - qv) / (T * T)
            lu[1, r_lim + k] = 2.0 * (q_lohi[1, k] - qv) / (T * T)
        elif all_limits:
            lu[0, r_lim + k] = -INF
            lu[1, r_lim + k] = INF
    for i in range(2):
        if (stance[i] > 0 and not all_limits) or not T > 0.0:
            # (the OSQP problems hold the swing leg's rows only)
            for k in range(nl):
                lu[0, r_lim + nl * i + k] = -INF
                lu[1, r_lim + nl * i + k] = INF
        elif stance[i] == 0 and gains[KNEE_MIN] > 0.0 and swing_target[6 * i + 5] > 0.0:
            # the foot is to rise: the knee's limit on the straight side is the bend
            j, Tk = knee[i], gains[KNEE_HORIZON]
            r = r_lim + j
            qv = q[lim_q[j]] + Tk * v[lim_v[j]]
            if layout[KNEE_FLEXION] > 0:
                lo = 2.0 * (max(q_lohi[0, j], gains[KNEE_MIN]) - qv) / (Tk * Tk)
                lu[0, r] = min(max(lu[0, r], lo), lu[1, r])
            else:
                hi = 2.0 * (min(q_lohi[1, j], -gains[KNEE_MIN]) - qv) / (Tk * Tk)
                lu[1, r] = max(min(lu[1, r], hi), lu[0, r])


@njit(cache=True)
def torques(stack, nt, h, v_act, y, effort, tau):
    """The actuator efforts of a solution, ``tau = B^T (A_dyn y + h)`` (the dynamics
    rows of ``stack`` from row ``nt``), clipped to ``effort``."""
    ny = stack.shape[1]
    for k in range(v_act.shape[0]):
        r = nt + v_act[k]
        s = h[v_act[k]]
        for j in range(ny):
            s += stack[r, j] * y[j]
        tau[k] = min(max(s, -effort[k]), effort[k])


@njit(cache=True)
def reduce(Q, lin, A, lu, vi, rid, d, H, q_red, A_red, lu_red):
    """A contact mode's dense problem in scaled variables ``y[vi] = d x``: the cost
    ``H = D Q[vi, vi] D``, ``q_red = D lin[vi]``, the rows ``A_red = A[rid, vi] D`` and
    their bounds ``lu_red = lu[:, rid]``."""
    n = vi.shape[0]
    for a in range(n):
        q_red[a] = lin[vi[a]] * d[a]
        for b in range(n):
            H[a, b] = Q[vi[a], vi[b]] * d[a] * d[b]
    for r in range(rid.shape[0]):
        lu_red[0, r] = lu[0, rid[r]]
        lu_red[1, r] = lu[1, rid[r]]
        for b in range(n):
            A_red[r, b] = A[rid[r], vi[b]] * d[b]
