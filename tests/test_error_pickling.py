"""calibkit's errors survive pickling (what a ``simulate --jobs`` worker's error goes
through on its way to the command's process) with their message, attributes and exit
status: the classes whose ``__init__`` takes other arguments than the message had raised a
TypeError when unpickled, which the pool reports instead of the error."""

from __future__ import annotations

import inspect
import pickle

import pytest

import calibkit.errors as errors

EXAMPLES = [
    errors.InputError("bad value", file="m.csv", row=3, column="q2"),
    errors.InvalidOption("count", -1, "an integer >= 1"),
    errors.UnknownParameter("zz", ("a1", "d1"), option="fixed"),
    errors.NumericalError("no solution"),
    errors.RankDeficient("not identified", ("a2",), (2,)),
    errors.NoConvergence("no convergence", 50, "max_nfev"),
    errors.UnreachableTargets("out of reach", (1, 4)),
    errors.UnsafeTargets("unsafe", ((1, "jump", "q4 by 90 deg"),)),
]


def test_every_error_class_has_an_example():
    classes = {c for c in vars(errors).values() if inspect.isclass(c)
               and issubclass(c, errors.CalibkitError) and c is not errors.CalibkitError}
    assert classes == {type(e) for e in EXAMPLES}


@pytest.mark.parametrize("error", EXAMPLES, ids=lambda e: type(e).__name__)
def test_an_error_survives_pickling(error):
    copy = pickle.loads(pickle.dumps(error))
    assert type(copy) is type(error) and str(copy) == str(error)
    assert copy.__dict__ == error.__dict__ and copy.exit_status == error.exit_status
