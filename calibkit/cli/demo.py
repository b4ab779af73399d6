"""``calibkit demo``: forward and inverse kinematics of the built-in IRB 6600 (a check that
the installation works; the thesis simulation is ``calibkit simulate``)."""

from __future__ import annotations

import click
import numpy as np
import pinocchio as pin

from calibkit.cli.command import CalibkitCommand
from calibkit.cli.options import input_files
from calibkit.cli.types import integer_range
from calibkit.io.atomic import check_output_folder, write_folder
from calibkit.io.columns import pose_cells
from calibkit.io.csv_table import format_csv, format_number
from calibkit.io.json_files import json_text
from calibkit.model.parametric import ParametricModel
from calibkit.robots.registry import load_robot

DEMO_FILES = ("joints.csv", "poses.csv", "ik.csv", "summary.json")


@click.command("demo", cls=CalibkitCommand)
@click.option("--count", default=20, show_default=True, type=integer_range(1, 100_000),
              help="Random configurations inside the joint limits.")
@click.option("--seed", default=0, show_default=True, type=integer_range(0, None),
              help="Random seed.")
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False),
              help="Folder for joints.csv, poses.csv, ik.csv and summary.json.")
def demo_command(count, seed, out_dir):
    """FK of random IRB 6600 configurations, then all closed-form IK branches of each pose."""
    check_output_folder("out", out_dir, DEMO_FILES, input_files(None))
    robot = load_robot("irb6600")
    model = ParametricModel(robot.chain)
    q = np.random.default_rng(seed).uniform(robot.chain.lower, robot.chain.upper,
                                            (count, robot.chain.n_joints))
    joint_header = [f"q{k}" for k in range(1, 7)]
    joint_rows, pose_rows, ik_rows = [], [], []
    worst_m = worst_rad = 0.0
    branches = []
    for i, qi in enumerate(q):
        pose = model.fk(qi)
        joint_rows.append([format_number(v) for v in qi])
        pose_rows.append([format_number(v) for v in pose_cells(pose)])
        solutions = robot.closed_form_ik.solve(pose)
        branches.append(len(solutions))
        for s in solutions:
            error = pin.log6(model.fk(s.q).actInv(pose)).vector
            worst_m = max(worst_m, float(np.linalg.norm(error[:3])))
            worst_rad = max(worst_rad, float(np.linalg.norm(error[3:])))
            ik_rows.append([str(i), str(s.branch)] + [format_number(v) for v in s.q])
    summary = {
        "robot": robot.name, "configurations": count, "seed": seed,
        "home_pose_mm": [round(float(v), 9) for v in pose_cells(model.fk(np.zeros(6)))[:3]],
        "branches_per_pose": {str(k): branches.count(k) for k in sorted(set(branches))},
        "max_fk_ik_error": {"position_m": worst_m, "rotation_rad": worst_rad},
    }
    write_folder(out_dir, inputs=input_files(None), files={
        "joints.csv": format_csv(joint_header, joint_rows),
        "poses.csv": format_csv(["x", "y", "z", "gx", "gy", "gz"], pose_rows),
        "ik.csv": format_csv(["pose", "branch", *joint_header], ik_rows),
        "summary.json": json_text(summary)})
    click.echo(f"IRB 6600: home pose of L = {summary['home_pose_mm']} mm; {count} random "
               f"poses, {len(ik_rows)} IK branches, worst FK(IK) error {worst_m:.2e} m / "
               f"{worst_rad:.2e} rad; wrote {out_dir}")
