"""Write a measurement set in the CSV format of INTERFACE.md (mm, rad)."""

from __future__ import annotations

import math

from calibkit.geometry import euler_zyx_from_rotation
from calibkit.io.columns import joint_cells
from calibkit.io.csv_table import format_csv, format_number
from calibkit.measurements import PAYLOAD_COLUMNS, MeasurementKind, MeasurementSet
from calibkit.model.chain import KinematicChain
from calibkit.units import m_to_mm


def format_measurements(measurements: MeasurementSet, chain: KinematicChain,
                        with_sigmas: bool = True) -> str:
    """CSV text: q1..qN, then x, y, z, gx, gy, gz (pose), x, y, z (position data of the
    end-effector frame's point: ``point_is_frame``) or x1, y1, z1, ... (markers),
    then the sigmas sx, sy, sz (mm) and sgx, sgy, sgz (rad), then each pose's payload
    (payload_kg, payload_com_x_mm.., where the set states them); a marker not seen has empty
    cells."""
    pose = measurements.kind is MeasurementKind.POSE
    header = [f"q{k}" for k in range(1, chain.n_joints + 1)]
    if pose:
        header += ["x", "y", "z", "gx", "gy", "gz"]
    elif measurements.point_is_frame:  # the end-effector frame's point, as it was read
        header += ["x", "y", "z"]
    else:
        header += [f"{a}{k}" for k in measurements.marker_ids for a in "xyz"]
    if with_sigmas:
        header += ["sx", "sy", "sz"] + (["sgx", "sgy", "sgz"] if pose else [])
    payloads = measurements.payloads
    if payloads is not None:  # each pose's payload (kg; mm in the tip frame)
        header += list(PAYLOAD_COLUMNS)
    rows = []
    for i in range(len(measurements)):
        cells = list(joint_cells(measurements.joints[i], chain))
        cells += list(m_to_mm(measurements.positions[i]).ravel())
        if pose:
            cells += list(euler_zyx_from_rotation(measurements.pose_rotations()[i]))
        if with_sigmas:
            cells += list(m_to_mm(measurements.sigma_position[i]))
            if pose:
                cells += list(measurements.pose_sigma_rotation()[i])
        if payloads is not None:
            cells += [float(payloads.mass_kg[i]), *m_to_mm(payloads.com_tip_m[i])]
        rows.append(["" if math.isnan(v) else format_number(v) for v in cells])
    return format_csv(header, rows)
