"""PushDisturbance: the force over its window, and as a Context parameter."""
import math

import numpy as np
import pytest

from drake_dcm.systems.push_disturbance import PushDisturbance



def test_push_disturbance_window():
    p = PushDisturbance([100.0, -50.0], start=1.0, duration=0.1)
    ctx = p.CreateDefaultContext()
    samples = []
    for k in range(0, 2000):
        ctx.SetTime(k * 1e-3)
        samples.append(p.get_output_port().Eval(ctx)[0])
    assert sum(1 for v in samples if v == 100.0) == 100
    ctx.SetTime(1.05)
    assert np.allclose(p.get_output_port().Eval(ctx), [100.0, -50.0, 0.0])


def test_push_force_is_a_context_parameter():
    p = PushDisturbance([100.0, 0.0], start=1.0, duration=0.1)
    ctx = p.CreateDefaultContext()
    ctx.SetTime(1.05)
    assert p.get_output_port().Eval(ctx)[0] == 100.0
    p.set_force(ctx, [0.0, -30.0])          # at the same time: the output's cache follows
    assert np.array_equal(p.get_output_port().Eval(ctx), [0.0, -30.0, 0.0])
    with pytest.raises(ValueError, match="push.force"):
        p.set_force(ctx, [math.nan, 0.0])
