"""The whole-body QP's compiled kernels against Drake and numpy."""
import numpy as np
import pytest
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.common.eigen_geometry import AngleAxis

from drake_dcm.systems import wbc_qp_kernel as K


def _log(E):
    aa = RotationMatrix(E).ToAngleAxis()
    return aa.axis() * aa.angle()


def _rotations():
    rng = np.random.default_rng(7)
    Rs = [np.eye(3), RollPitchYaw(1e-8, -2e-8, 3e-9).ToRotationMatrix().matrix()]
    Rs += [RollPitchYaw(*rng.uniform(-np.pi, np.pi, 3)).ToRotationMatrix().matrix()
           for _ in range(50)]
    # within 8 degrees of a half turn, about random axes (the symmetric-part branch)
    for _ in range(20):
        axis = rng.standard_normal(3)
        angle = np.pi - rng.uniform(0.0, 0.14)
        Rs.append(RotationMatrix(AngleAxis(angle, axis / np.linalg.norm(axis))).matrix())
    # a half turn and just short of it, where the antisymmetric part is (nearly) zero
    for u in (None, 9, 7, 5):
        axis = rng.standard_normal(3)
        angle = np.pi - (0.0 if u is None else 10.0 ** -u)
        Rs.append(RotationMatrix(AngleAxis(angle, axis / np.linalg.norm(axis))).matrix())
    return Rs


@pytest.mark.parametrize("k", range(76))
def test_rotation_error_is_the_log_map(k):
    """rotation_error(R_des, R) is the rotation vector of R_des R^T, Drake's angle-axis,
    for small angles, any angle and angles near pi."""
    R = _rotations()[k]
    R_des = RollPitchYaw(0.0, 0.0, 0.3).ToRotationMatrix().matrix()
    R_cur = R.T @ R_des      # R_des R_cur^T = R
    out = np.zeros(3)
    K.rotation_error(np.ascontiguousarray(R_des), np.ascontiguousarray(R_cur), out)
    ref = _log(R)
    if np.linalg.norm(ref) > np.pi - 1e-6:     # a half turn: +-axis are the same rotation
        assert min(np.abs(out - ref).max(), np.abs(out + ref).max()) < 1e-6
    else:
        np.testing.assert_allclose(out, ref, atol=1e-9)


def test_torques_are_the_clipped_actuated_dynamics_rows():
    rng = np.random.default_rng(1)
    nt, nv, ny = 5, 8, 11
    stack = rng.standard_normal((nt + nv, ny))
    h, y = rng.standard_normal(nv), rng.standard_normal(ny)
    v_act = np.array([6, 2, 7, 3], dtype=np.int64)
    effort = np.array([0.5, 10.0, 0.1, 10.0])
    tau = np.zeros(4)
    K.torques(stack, nt, h, v_act, y, effort, tau)
    ref = np.clip(stack[nt + v_act] @ y + h[v_act], -effort, effort)
    np.testing.assert_allclose(tau, ref, atol=1e-12)
    assert (np.abs(tau) == effort).any()      # a clipped one among them
