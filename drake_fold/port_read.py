"""Reading an input port that may have no value, at the cost of one pybind call.

The controller's systems accept optional inputs (a sensor a cell may not have, a signal only
some stations give). ``port.Eval`` raises for a port that is neither connected nor fixed;
``port.HasValue`` before every ``Eval`` says so ahead, but in a built Diagram every such input
is connected, so that check is a second crossing into C++ per read, dozens per control period.
:func:`eval_or` evaluates first and asks only when the evaluation failed.
"""

from __future__ import annotations


def eval_or(port, context, default=None):
    """``port.Eval(context)``, or ``default`` when the port has no value.

    Args:
        port: a Drake ``InputPort`` of the system that owns ``context``.
        context: that system's Context.
        default: what an unconnected, unfixed port reads as.

    Raises:
        RuntimeError: evaluating a port that has a value failed (an upstream calculation's
            error is not mistaken for a missing input).
    """
    try:
        return port.Eval(context)
    except RuntimeError:
        if port.HasValue(context):
            raise
        return default
