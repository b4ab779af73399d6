"""Every command's outputs on fixed inputs are the pinned ones (issue #14: behaviour
unchanged by the API refactoring; any intentional change updates tests/golden/expected with
scripts/update_golden.py in the same commit). Numbers are compared up to the rounding that
differs between library builds (tests/numeric_text.py), the rest as text."""

from __future__ import annotations

from tests.golden_run import EXPECTED, run_all
from tests.numeric_text import first_difference


def test_outputs_are_the_pinned_ones(tmp_path):
    outputs = run_all(tmp_path)
    expected = {p.relative_to(EXPECTED).as_posix(): p.read_text()
                for p in sorted(EXPECTED.rglob("*")) if p.is_file()}
    assert sorted(outputs) == sorted(expected)
    changed = {name: difference for name in outputs
               if (difference := first_difference(expected[name], outputs[name]))}
    assert not changed, f"outputs differ from tests/golden/expected: {changed}"
