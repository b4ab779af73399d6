"""YAML as calibkit writes it: safe, keys in their order, a list of plain values (a matrix's
row, a range, a point) on a line (wrapped at YAML's width), as calibkit's JSON has it."""

from __future__ import annotations

from typing import Any

import yaml

# libyaml's emitter when PyYAML has it (its wheels do): the same text as the pure-Python one,
# four times faster (a calibration's parameters.yaml, with its covariance: 30 ms -> 7 ms)
_SafeDumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


class _RowsInlineDumper(_SafeDumper):  # type: ignore[misc, valid-type]  # a variable base, C or Python
    """YAML's safe dumper writing a list of plain values in flow style (``[1.0, 0.5]``) and
    everything else in block style."""

    def represent_list(self, data: Any) -> yaml.SequenceNode:
        """A sequence, in flow style if none of its items is a list or mapping."""
        node = super().represent_list(data)
        node.flow_style = not any(isinstance(v, dict | list | tuple) for v in data)
        return node


_RowsInlineDumper.add_representer(list, _RowsInlineDumper.represent_list)


def yaml_text(document: Any) -> str:
    """``document`` (dicts, lists and plain values) as YAML text."""
    return yaml.dump(document, Dumper=_RowsInlineDumper, sort_keys=False)
