"""``replace`` for the controller's frozen state dataclasses, at a fraction of the cost.

The per-tick states (:class:`~drake_fold.control.mpc_core.FollowerState`,
:class:`~drake_fold.decision.task_state.TaskState`, the grasp and admittance states) are frozen
dataclasses changed by making a new one with some fields replaced, several times per control
tick. :func:`dataclasses.replace` re-runs ``__init__`` over every field (about 10 µs for the
task state here); these classes have no ``__post_init__`` and no ``__slots__``, so copying
the instance dictionary and overwriting the changed entries gives the same object.
"""

from __future__ import annotations


def replace(obj, /, **changes):
    """A copy of the frozen dataclass instance ``obj`` with ``changes`` applied.

    Same result as :func:`dataclasses.replace` for dataclasses without ``__post_init__``,
    ``InitVar`` or ``field(init=False)`` (the controller's states).

    Raises:
        TypeError: a name in ``changes`` is not a field of ``obj``.
    """
    fields = type(obj).__dataclass_fields__
    for name in changes:
        if name not in fields:
            raise TypeError(f"{type(obj).__name__} has no field {name!r}")
    new = object.__new__(type(obj))
    state = new.__dict__
    state.update(obj.__dict__)
    state.update(changes)
    return new
