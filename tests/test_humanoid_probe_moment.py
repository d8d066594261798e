"""The probe's measured moment about the CoM, sum (p_i - c) x f_i, uses a row-wise cross
product of its own (np.cross is slow on small arrays): it is the cross product."""
import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from drake_dcm.systems.humanoid_probe import _cross

import properties

properties.load_profile()

vectors = arrays(np.float64, st.tuples(st.integers(1, 8), st.just(3)),
                 elements=st.floats(-10.0, 10.0, allow_nan=False))


@given(vectors, st.data())
def test_row_wise_cross_product_is_the_cross_product(a, data):
    b = data.draw(arrays(np.float64, a.shape, elements=st.floats(-10.0, 10.0, allow_nan=False)))
    np.testing.assert_allclose(_cross(a, b), np.cross(a, b), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(_cross(a[0], b[0]), np.cross(a[0], b[0]), rtol=1e-12, atol=1e-12)
