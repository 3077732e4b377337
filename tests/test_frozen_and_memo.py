"""The frozen-state replace equals dataclasses.replace; the kinematics memos return the
uncached results and keep only the last few joint vectors."""

import dataclasses

import numpy as np
import pytest

from drake_fold import kinematics as kin
from drake_fold.control.diff_ik_core import _grasp_kinematics, grasp_kinematics
from drake_fold.control.mpc_core import FollowerState
from drake_fold.decision.task_state import TaskState
from drake_fold.numerics.frozen import replace


@pytest.mark.parametrize("state, changes", [
    (TaskState(), {"since": 2.5, "fold_index": 1}),
    (FollowerState(), {"status": 1, "p": np.ones(3), "yaw": 0.3}),
])
def test_replace_equals_dataclasses_replace(state, changes):
    fast, slow = replace(state, **changes), dataclasses.replace(state, **changes)
    assert type(fast) is type(state) and fast is not state
    for f in dataclasses.fields(state):
        a, b = getattr(fast, f.name), getattr(slow, f.name)
        if isinstance(a, np.ndarray):
            assert np.array_equal(a, b, equal_nan=True)
        elif isinstance(a, float) and np.isnan(a):
            assert np.isnan(b)
        else:
            assert a == b or a is b
    with pytest.raises(dataclasses.FrozenInstanceError):
        fast.status = 3
    with pytest.raises(TypeError, match="no field"):
        replace(state, no_such_field=1)


def test_kinematics_memos_match_the_uncached_results_and_stay_small():
    rng = np.random.default_rng(7)
    qs = rng.uniform(-2.0, 2.0, (12, 7))
    for q in np.vstack([qs, qs[::-1]]):
        assert kin.scalar_chain(q) == kin._scalar_chain(q)
        R, p, J = grasp_kinematics(q)
        R0, p0, J0 = _grasp_kinematics(q)
        np.testing.assert_array_equal(R, R0)
        np.testing.assert_array_equal(J, J0)
        p[:] = 0.0  # a caller writing into its copy does not reach the memo
        np.testing.assert_array_equal(grasp_kinematics(q)[1], p0)
    assert len(kin._CHAIN_MEMO) <= kin._CHAIN_MEMO_SIZE
