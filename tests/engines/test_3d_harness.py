"""The 3-D harness's rules on a trace: the planar failure categories."""

from __future__ import annotations

import math

import pytest

from impactbench import scene3d as s3
from impactbench.engine3d import Trace3D, check_trace3d
from impactbench.engine_api import EngineError, Settings

from .scenes3d import SPHERE_RADIUS, sliding_sphere

REST = s3.State3D((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def _trace(velocity=(1.0, 0.0, 0.5), *, penetration=0.0, contact_steps=3, separated=True) -> Trace3D:
    return Trace3D(
        bodies=(s3.State3D(velocity, (0.0, 0.0, 0.0)), REST),
        impulse=(0.0, 0.0, 1.5),
        max_penetration=penetration,
        steps=10,
        contact_steps=contact_steps,
        separated=separated,
    )


@pytest.mark.parametrize(
    ("trace", "category"),
    [
        (_trace((math.nan, 0.0, 0.5)), "nan"),
        (_trace(penetration=1.01 * SPHERE_RADIUS), "tunnelled"),
        (_trace(contact_steps=0), "no-contact"),
        (_trace(separated=False), "no-separation"),
        # 2.5 J before (1 kg at |v| = sqrt(5) m/s), 3.125 J after: a gain
        (_trace((2.0, 0.0, 1.5)), "energy-gain"),
    ],
)
def test_a_trace_that_is_no_answer_gets_its_category(trace, category):
    with pytest.raises(EngineError) as failure:
        check_trace3d(sliding_sphere(), Settings(), trace)
    assert failure.value.category == category


def test_an_answer_passes():
    check_trace3d(sliding_sphere(), Settings(), _trace(penetration=0.5 * SPHERE_RADIUS))
