"""A chain's segment transforms for given parameter values, all segments multiplied out
together in numpy: the elements of every segment as one table (segment, position) of indices
into [the parameters' elementary transforms | the constants | identity], multiplied position
by position (an SE3 product per element in Python cost 6 us each, 0.26 ms for the IRB 6600's
43 parameters; these 0.07 ms)."""

from __future__ import annotations

import numpy as np

from calibkit.model.parameters import MotionKind, ParameterTable

IDENTITY4 = np.eye(4)


class ElementaryTransforms:
    """Rotations about / translations along each parameter's local axis, written in place:
    where each value goes is worked out once per chain."""

    def __init__(self, is_rotation: np.ndarray, axis: np.ndarray) -> None:
        rows = np.arange(len(axis))
        self.translation = rows[~is_rotation]
        self.translation_axis = axis[~is_rotation]
        self.rotation = rotation = rows[is_rotation]
        first, second = (axis[rotation] + 1) % 3, (axis[rotation] + 2) % 3  # right-handed
        self.cosine_at = (np.concatenate([rotation, rotation]), np.concatenate([first, second]),
                          np.concatenate([first, second]))
        self.sine_at = (np.concatenate([rotation, rotation]), np.concatenate([first, second]),
                        np.concatenate([second, first]))

    def set(self, out: np.ndarray, values: np.ndarray) -> None:
        """``out[:P]`` (P, 4, 4; identity where no value goes) for the values (m, rad)."""
        out[self.translation, self.translation_axis, 3] = values[self.translation]
        angles = values[self.rotation]
        out[self.cosine_at] = np.tile(np.cos(angles), 2)
        sines = np.sin(angles)
        out[self.sine_at] = np.concatenate([-sines, sines])


class SegmentProducts:
    """The segment transforms of a chain whose segments are ``segments`` (tuples of constant
    ``pin.SE3`` and indices into ``table``), as 4x4 matrices, for parameter values. Its
    arrays are only read after construction, so one instance serves any number of callers
    and threads."""

    def __init__(self, table: ParameterTable, segments) -> None:
        n_params = len(table)
        self.is_rotation = np.array([p.kind is MotionKind.ROTATION for p in table])
        self.axis = np.array([p.axis for p in table], dtype=int)
        self.segment_of = np.zeros(n_params, dtype=int)  # the segment each parameter is in
        constants: list[np.ndarray] = []
        layout: list[list[int]] = []
        for j, segment in enumerate(segments):
            row = []
            for element in segment:
                if isinstance(element, int):
                    self.segment_of[element] = j
                    row.append(element)
                else:
                    row.append(n_params + len(constants))
                    constants.append(np.array(element.homogeneous))
            layout.append(row)
        identity = n_params + len(constants)
        width = max(len(row) for row in layout)
        self._layout = np.array([row + [identity] * (width - len(row)) for row in layout])
        self._elementary = ElementaryTransforms(self.is_rotation, self.axis)
        self._transforms = np.concatenate([np.tile(IDENTITY4, (n_params, 1, 1)),
                                           np.array(constants + [IDENTITY4]).reshape(-1, 4, 4)])
        self._identities = np.tile(IDENTITY4, (len(layout), 1, 1))
        self.position_of = np.zeros(n_params, dtype=int)  # where it is in its segment
        for row in layout:
            for k, index in enumerate(row):
                if index < n_params:
                    self.position_of[index] = k

    def evaluate(self, values: np.ndarray, before: bool = False
                 ) -> tuple[np.ndarray, np.ndarray | None]:
        """(the segment transforms (segments, 4, 4), and with ``before`` the products of the
        elements before each position (segments, width, 4, 4), else None) for ``values``
        (m, rad)."""
        # [elementary transforms | constants], a copy per call: one evaluator serves every
        # user of its chain, threads included (a shared buffer gave one thread's values to
        # another: review r220b)
        transforms = self._transforms.copy()
        self._elementary.set(transforms, np.asarray(values, dtype=float))
        elements = transforms[self._layout]  # (segments, width, 4, 4)
        partials = np.empty_like(elements) if before else None
        partial = self._identities
        for k in range(elements.shape[1]):
            if partials is not None:
                partials[:, k] = partial
            partial = partial @ elements[:, k]
        return partial, partials
