"""A scripted mutation check (issue #16): plausible one-line bugs put into key places, one
at a time; each must make the tests that guard that place fail. Prints one line per mutant
and the score; exits 1 if any mutant survives (or no longer applies: the list is then stale).

Usage: python scripts/mutation_check.py [--only SUBSTRING] [--timeout S]

Each mutant: (file, the exact original text, its replacement, the test files to run). The
original file is restored after every mutant, also on Ctrl-C.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Mutant:
    name: str
    path: str
    original: str
    mutated: str
    tests: tuple[str, ...]


T = "tests/"
MUTANTS = [
    # identification (#16's list)
    Mutant("LM converged when its budget runs out", "calibkit/identification/solvers.py",
           "bool(result.status > 0)", "bool(result.status >= 0)",
           (T + "test_identification_statistics.py", T + "test_identification.py")),
    Mutant("covariance without the variance factor", "calibkit/identification/identify.py",
           "chart.covariance((root @ root.T) * factor, free)",
           "chart.covariance((root @ root.T), free)",
           (T + "test_identification_statistics.py",)),
    Mutant("default sigma not converted mm -> m", "calibkit/measurements.py",
           "DEFAULT_SIGMA_POSITION_M = 5e-5", "DEFAULT_SIGMA_POSITION_M = 0.05",
           (T + "test_identification_statistics.py",)),
    Mutant("outliers ignore the leverage", "calibkit/identification/identify.py",
           "np.sqrt(factor * (1.0 - leverage))", "np.sqrt(factor * 1.0)",
           (T + "test_identification_statistics.py", T + "test_identification.py")),
    Mutant("QR rank tolerance 100 times larger", "calibkit/identification/identifiability.py",
           "    tol = relative * scale", "    tol = 100 * relative * scale",
           (T + "test_identification_design.py", T + "test_cli_identify.py")),
    Mutant("the half turn of a frame keeps the next link's alpha, a and beta",
           "calibkit/model/equivalent_charts.py", "            out[list(negated)] *= -1.0",
           "            pass", (T + "test_equivalent_charts.py",)),
    Mutant("simulation errors taken in the chart the fit ended in",
           "calibkit/model/equivalent_charts.py",
           "        if turned < now:", "        if False:", (T + "test_urdf_arms.py",)),
    Mutant("QR rank tolerance back at rows x eps (round-off columns identifiable)",
           "calibkit/identification/identifiability.py",
           "RANK_TOLERANCE = float(np.sqrt(np.finfo(float).eps))", "RANK_TOLERANCE = 0.0",
           (T + "test_urdf_arms.py",)),
    Mutant("orientation error the other way round", "calibkit/identification/problem.py",
           "log3_batch(rotations_measured @ np.swapaxes(rotations_computed, 1, 2))",
           "log3_batch(rotations_computed @ np.swapaxes(rotations_measured, 1, 2))",
           (T + "test_identification_rotations.py", T + "test_identification.py",
            T + "test_identification_jacobian.py")),
    Mutant("weights multiply instead of divide", "calibkit/identification/problem.py",
           "self.weights = 1.0 / measurements.sigma_rows().ravel()",
           "self.weights = measurements.sigma_rows().ravel()",
           (T + "test_identification.py", T + "test_identification_statistics.py")),
    Mutant("O1 with sqrt(k) multiplied", "calibkit/observability.py",
           "np.exp(np.mean(np.log(s))) / np.sqrt(k)", "np.exp(np.mean(np.log(s))) * np.sqrt(k)",
           (T + "test_selection.py", T + "test_cli_selection.py", T + "test_golden_outputs.py")),
    # selection
    Mutant("DETMAX adds the worst candidate", "calibkit/selection/detmax.py",
           "added = int(outside[int(np.argmax(state.trial(outside, +1.0)))])",
           "added = int(outside[int(np.argmin(state.trial(outside, +1.0)))])",
           (T + "test_selection.py",)),
    # set-up and registration
    Mutant("guessed base composed behind the robot's own", "calibkit/workflows/prepare.py",
           "base_fixed=guess.measurement_T_robot * robot.mdh.base_fixed",
           "base_fixed=robot.mdh.base_fixed * guess.measurement_T_robot",
           (T + "test_setup_fit.py",)),
    Mutant("Kabsch without the reflection fix", "calibkit/registration.py",
           "rotation = u @ np.diag([1.0, 1.0, d]) @ vt", "rotation = u @ vt",
           (T + "test_registration.py",)),
    Mutant("registration accepts a mirror", "calibkit/io/registration_json.py",
           "if np.linalg.det(rotation) < 0:", "if np.linalg.det(rotation) < -2:",
           (T + "test_hostile_inputs.py",)),
    # files and units
    Mutant("deviations of lengths in mm, not um", "calibkit/model/parameters.py",
           'Quantity.LENGTH: ("m", "mm", MM_PER_M, "um", UM_PER_M,',
           'Quantity.LENGTH: ("m", "mm", MM_PER_M, "um", MM_PER_M,',
           (T + "test_cli_identify.py", T + "test_golden_outputs.py")),
    Mutant("RAPID quaternion x, y, z, w", "calibkit/export/rapid.py",
           "wxyz = np.array([quaternion.w, quaternion.x, quaternion.y, quaternion.z])",
           "wxyz = np.array([quaternion.x, quaternion.y, quaternion.z, quaternion.w])",
           (T + "test_correct.py",)),
    Mutant("folder output written in place", "calibkit/io/atomic.py",
           "staging = Path(tempfile.mkdtemp(dir=target.parent, prefix=_PREFIX))",
           "staging = target; target.mkdir(parents=True, exist_ok=True)",
           (T + "test_outputs_atomic.py",)),
    Mutant("FIFOs and devices replaced", "calibkit/io/atomic.py",
           "if mode is not None and not stat.S_ISREG(mode):",
           "if mode is not None and stat.S_ISDIR(mode):",
           (T + "test_outputs_atomic.py",)),
    Mutant("underscores in numbers", "calibkit/io/numbers.py",
           r'_DECIMAL = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?", re.ASCII)',
           r'_DECIMAL = re.compile(r"[+-]?(?:[\d_]+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?", re.ASCII)',
           (T + "test_hostile_inputs.py",)),
    Mutant("joint limits far too wide", "calibkit/io/columns.py",
           "LIMIT_MARGIN_SHARE = 0.05", "LIMIT_MARGIN_SHARE = 50.0",
           (T + "test_hostile_inputs.py",)),
    Mutant("length scale never checked", "calibkit/workflows/prepare.py",
           "SCALE_TOLERANCE = 3.0", "SCALE_TOLERANCE = 3e6",
           (T + "test_hostile_inputs.py",)),
    Mutant("no-command is a success", "calibkit/cli/app.py",
           "f\"({', '.join(sorted(COMMANDS))})\", err=True)\n        return 2",
           "f\"({', '.join(sorted(COMMANDS))})\", err=True)\n        return 0",
           (T + "test_hostile_inputs.py",)),
    # calibrated URDF and correct
    Mutant("the tool's twist not folded into the last joint",
           "calibkit/export/calibrated_urdf.py", "twist, remainder = split_twist(",
           "remainder, twist = split_twist(", (T + "test_calibrated_urdf.py",)),
    # compliance (#12)
    Mutant("deflection against the torque", "calibkit/dynamics/deflection.py",
           "q_next = q + c * torques", "q_next = q - c * torques",
           (T + "test_compliance_deflection.py", T + "test_compliance_kinematics.py")),
    Mutant("gravity torque with the motors' sign", "calibkit/dynamics/gravity.py",
           "torques = -np.reshape(g, ", "torques = np.reshape(g, ",
           (T + "test_gravity_torques.py",)),
    Mutant("compliance Jacobian scaled by the wrong torque axis",
           "calibkit/dynamics/deflection.py",
           "d_dc = d_dq * deflection.torques[:, None, :]",
           "d_dc = d_dq * deflection.torques[:, :, None]",
           (T + "test_compliance_jacobian.py",)),
    Mutant("payload centre of mass left in mm", "calibkit/dynamics/setup.py",
           "x, y, z = (float(v) for v in mm_to_m(np.array(com)))",
           "x, y, z = (float(v) for v in com)",
           (T + "test_compliance_setup.py", T + "test_compliance_outputs.py")),
    # selection and its certificate (#15)
    Mutant("exchange accepts no improving pair", "calibkit/selection/detmax.py",
           "needed = state.score + _IMPROVEMENT\n", "needed = state.score + 1.0\n",
           (T + "test_selection.py",)),
    Mutant("capped-simplex projection off the constraint", "calibkit/selection/bound.py",
           "(sums[first] - count) / drop * (shifts[last] - shifts[first])",
           "(sums[first] - count) / drop * 0.5 * (shifts[last] - shifts[first])",
           (T + "test_design_bound.py",)),
    Mutant("D-optimal gradient without the inverse", "calibkit/selection/bound.py",
           "return logdet, weighted.traces(covariance)",
           "return logdet, weighted.traces(information)",
           (T + "test_design_bound.py",)),
    # URDF continuous joints
    Mutant("continuous joints keep the placeholder limits", "calibkit/model/urdf_chain.py",
           "lower=np.where(continuous, -np.inf, self.model.lowerPositionLimit),",
           "lower=np.where(continuous, -CONTINUOUS_LIMIT_RAD, self.model.lowerPositionLimit),",
           (T + "test_continuous_joints.py",)),
    Mutant("a joint named like a link kept for Pinocchio", "calibkit/model/urdf_chain.py",
           'clashing = {j.get("name") for j in joints if j.get("name") in links}',
           'clashing = {j.get("name") for j in joints if j.get("name") in ()}',
           (T + "test_urdf_chain_errors.py",)),
    # correct keeps the configuration (#13)
    Mutant("a configuration change passes", "calibkit/workflows/correct.py",
           "            if changed:\n                problems.append((\"configuration\"",
           "            if False:\n                problems.append((\"configuration\"",
           (T + "test_correct.py",)),
    # this session's (#15): the Gauss-Newton step, the elementary transforms, the workers'
    # signals and head start
    Mutant("Gauss-Newton steps uphill", "calibkit/identification/solvers.py",
           "return -scipy.linalg.solve_triangular(r, z, check_finite=False)",
           "return scipy.linalg.solve_triangular(r, z, check_finite=False)",
           (T + "test_identification_design.py", T + "test_identification.py")),
    Mutant("LM scaled by the Jacobian's columns (scipy 1.16's default)",
           "calibkit/identification/solvers.py", "x_scale=1.0,", 'x_scale="jac",',
           (T + "test_identification.py",)),
    Mutant("elementary rotations turned the wrong way",
           "calibkit/identification/kinematic_jacobian.py",
           "out[self.sine_at] = np.concatenate([-sines, sines])",
           "out[self.sine_at] = np.concatenate([sines, -sines])",
           (T + "test_identification_kinematics.py", T + "test_identification_jacobian.py")),
    Mutant("fork server keeps SIGINT", "calibkit/simulation/parallel.py",
           "handlers = {signum: signal.signal(signum, signal.SIG_IGN) for signum in "
           "GROUP_SIGNALS}",
           "handlers = {signum: signal.getsignal(signum) for signum in GROUP_SIGNALS}",
           (T + "test_hostile_inputs.py",)),
    Mutant("greedy removal's M^-1 downdated the wrong way", "calibkit/selection/removal.py",
           "covariance += g_j.T @ np.linalg.solve(identity - g_j @ b_j.T, g_j)",
           "covariance -= g_j.T @ np.linalg.solve(identity - g_j @ b_j.T, g_j)",
           (T + "test_selection.py",)),
    Mutant("a dropped interrupt is not recorded", "calibkit/cli/interrupts.py",
           "    record(signum)\n", "    pass\n", (T + "test_hostile_inputs.py",)),
    Mutant("outputs committed with an interrupt pending", "calibkit/io/atomic.py",
           "    try:\n        raise_if_pending()\n        yield",
           "    try:\n        yield", (T + "test_hostile_inputs.py",)),
    Mutant("group options read as one word", "calibkit/cli/early_workers.py",
           'position += 1 if "=" in args[position] else 2', "position += 1",
           (T + "test_early_workers.py",)),
    # 0.2.2: hostile inputs and other arms
    Mutant("the base folded onto the identity, not the robot's base_fixed",
           "calibkit/api/calibration.py",
           "vector[:n_chain],\n" + " " * 37 + "base_fixed_of(self.robot.chain))",
           "vector[:n_chain],\n" + " " * 37 + "None)",
           (T + "test_setup_fit.py",)),
    Mutant("an infinite limit bounds the turns", "calibkit/kinematics/angles.py",
           "if math.isfinite(upper) else math.inf", "if True else math.inf",
           (T + "test_continuous_joints.py",)),
    Mutant("a link's deviation taken modulo any number of turns",
           "calibkit/model/parameters.py",
           "min(abs(deviation), abs(deviation - turn), abs(deviation + turn))",
           "abs((deviation + np.pi) % turn - np.pi)", (T + "test_hostile_inputs.py",)),
    Mutant("a number accepted for a flag in --config", "calibkit/cli/config.py",
           "        if not isinstance(value, bool):", "        if False:",
           (T + "test_hostile_inputs.py",)),
    Mutant("a gross fit leaves no warning", "calibkit/identification/identify.py",
           "if not self.ratio > GROSS_MODEL_ERROR_RATIO:", "if True:",
           (T + "test_hostile_inputs.py",)),
    Mutant("the candidate search runs all its draws", "calibkit/selection/candidates.py",
           "(drawn >= EARLY_DRAWS and faced * max_draws < count * drawn)",
           "(drawn >= EARLY_DRAWS and faced * max_draws < 0)",
           (T + "test_simulate_robots.py",)),
    Mutant("the ghost's normals point inwards", "calibkit/visual/mesh_geometry.py",
           "np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])",
           "np.cross(corners[:, 2] - corners[:, 0], corners[:, 1] - corners[:, 0])",
           (T + "test_mesh_geometry.py",)),
    Mutant("numerical IK from one start", "calibkit/kinematics/inverse.py",
           "NUMERICAL_STARTS = 24", "NUMERICAL_STARTS = 1",
           (T + "test_inverse_kinematics.py",)),
    Mutant("PRESS trials without the base model", "calibkit/identification/stepwise.py",
           "order = [k for k in base.structural.candidates if k in wanted]", "order = []",
           (T + "test_stepwise.py",)),
    Mutant("marker offsets written over the compliances", "calibkit/visual/scene.py",
           "values[space.marker_start:] = np.asarray(inputs.marker_offsets_m).ravel()",
           "values[space.n_chain:] = np.asarray(inputs.marker_offsets_m).ravel()",
           (T + "test_view_scene.py",)),
    Mutant("no warning for a fit that interpolates", "calibkit/identification/identify.py",
           "if not self.equations or spare >= len(self.free):", "if True:",
           (T + "test_hostile_inputs.py",)),
    Mutant("--no-report still writes the report", "calibkit/api/simulation.py",
           "        if report:\n            selected = set(result.selected.rows)",
           "        if True:\n            selected = set(result.selected.rows)",
           (T + "test_simulate.py", T + "test_cli_kinematics.py")),
    Mutant("a set shown above its own certified O1 bound", "calibkit/selection/bound.py",
           "            return logdet\n        return self.upper_bound",
           "            return self.upper_bound\n        return self.upper_bound",
           (T + "test_design_bound.py",)),
    Mutant("view takes millimetres read as metres", "calibkit/cli/view.py",
           "        check_length_scale(robot, measurements)  #", "        pass  #",
           (T + "test_hostile_inputs.py",)),
    Mutant("view takes a selection naming a row twice", "calibkit/cli/view.py",
           "Counter(rows).items() if count > 1)", "Counter(rows).items() if count > 2)",
           (T + "test_hostile_inputs.py",)),
    Mutant("matplotlib imported with the reports' module", "calibkit/report/figures.py",
           'PLOTTING_MODULE = "calibkit.visual.plots"\n',
           'PLOTTING_MODULE = "calibkit.visual.plots"\nimportlib.import_module(PLOTTING_MODULE)\n',
           (T + "test_cli_help.py",)),
    Mutant("a full standard output reported without its name", "calibkit/cli/app.py",
           'numpy.errstate(all="ignore"), _named_stdout():',
           'numpy.errstate(all="ignore"), contextlib.nullcontext():',
           (T + "test_hostile_inputs.py",)),
    # the Python API's argument checks
    Mutant("a bool counts as an integer", "calibkit/arguments.py",
           "isinstance(value, numbers.Integral) and not isinstance(value, bool | np.bool_)",
           "isinstance(value, numbers.Integral)", (T + "test_api_arguments.py",)),
    Mutant("an open lower bound taken as closed", "calibkit/arguments.py",
           "(real <= low if low_open else real < low)", "real < low",
           (T + "test_api_arguments.py",)),
    Mutant("a selection method left unchecked", "calibkit/selection/select.py",
           '        set_field("method", choice(Method, "method", self.method))\n', "",
           (T + "test_api_arguments.py",)),
    Mutant("the path's step count left unchecked", "calibkit/api/poses.py",
           '    path_steps = integer("path_steps", path_steps, 1)\n', "",
           (T + "test_api_arguments.py",)),
    Mutant("a payload without compliance joints accepted by the API",
           "calibkit/identification/compliance.py",
           "return self.joints == NONE and self.setup != ComplianceSetup()",
           "return False", (T + "test_api_arguments.py", T + "test_hostile_inputs.py")),
    Mutant("a Registration object taken for its transform", "calibkit/api/calibration.py",
           '        return rigid_pose("registration", registration.robot_T_tracker,',
           '        return rigid_pose("registration", registration,',
           (T + "test_api_arguments.py",)),
    Mutant("the scene imports trimesh through Pinocchio's viser viewer",
           "calibkit/visual/meshcat_visualizer.py", '    blocked = "trimesh" not in',
           '    blocked = False and "trimesh" not in', (T + "test_cli_help.py",)),
    # 0.2.5
    Mutant("an identification reported in the chart its solver ended in",
           "calibkit/identification/identify.py", "estimate=chart.values,",
           "estimate=outcome.values,", (T + "test_equivalent_charts.py",)),
    Mutant("a half turn's covariance kept without its signs",
           "calibkit/model/equivalent_charts.py", "            signs[list(negated)] *= -1.0",
           "            pass", (T + "test_equivalent_charts.py",)),
    Mutant("a chain joint renamed for Pinocchio looked up by its URDF name only",
           "calibkit/model/frames.py", "for candidate in (name, name + CLASHING_JOINT_SUFFIX):",
           "for candidate in (name,):", (T + "test_gravity_torques.py",)),
    Mutant("chain joints called by the names Pinocchio reads them with",
           "calibkit/model/urdf_chain.py",
           "names = [urdf_joint_name(n) for n in full.names]", "names = list(full.names)",
           (T + "test_urdf_chain_errors.py", T + "test_calibrated_urdf.py")),
    Mutant("a joint origin kilometres away accepted", "calibkit/model/urdf_chain.py",
           "MAX_ORIGIN_DISTANCE_M = 1e4", "MAX_ORIGIN_DISTANCE_M = 1e300",
           (T + "test_hostile_inputs.py",)),
    Mutant("fixed joints named like a link left to Pinocchio as they are",
           "calibkit/model/urdf_chain.py",
           'clashing = {j.get("name") for j in joints if j.get("name") in links}',
           'clashing = {j.get("name") for j in joints if j.get("type") != "fixed" '
           'and j.get("name") in links}', (T + "test_urdf_chain_errors.py",)),
    Mutant("a renamed joint's internal name taken for a frame of the URDF",
           "calibkit/model/frames.py",
           "return not name.endswith(CLASHING_JOINT_SUFFIX) and bool(model.existFrame(name))",
           "return bool(model.existFrame(name))", (T + "test_urdf_chain_errors.py",)),
    Mutant("collision pairs removed through Pinocchio's live views of them",
           "calibkit/selection/workcell.py",
           "        for first, second in _pair_indices(self.geometry):",
           "        for first, second in ((p.first, p.second) for p in "
           "self.geometry.collisionPairs):", (T + "test_workcell.py",)),
    Mutant("a parameters file without a row applies the nominal silently",
           "calibkit/io/parameters_csv.py", "    if complete and missing:",
           "    if False and missing:", (T + "test_hostile_inputs.py",)),
    Mutant("measurement columns spelled otherwise ignored", "calibkit/measurements.py",
           "    _check_near_misses(table)\n", "", (T + "test_hostile_inputs.py",)),
    Mutant("a comment or ';'-separated first line read as a header",
           "calibkit/io/csv_table.py", "        _check_header_line(header, source)\n", "",
           (T + "test_hostile_inputs.py",)),
    Mutant("a repeated single-valued option keeps its last value", "calibkit/cli/command.py",
           "            if isinstance(parameter, click.Option) and count > 1 and not (",
           "            if False and (", (T + "test_hostile_inputs.py",)),
    Mutant("prismatic joint bounds read as degrees", "calibkit/cli/selection.py",
           "return np.deg2rad(values) if revolute else mm_to_m(",
           "return np.deg2rad(values) if True else mm_to_m(", (T + "test_cli_selection.py",)),
    Mutant("view --selection without a simulate summary's rows", "calibkit/cli/view.py",
           'rows = document.get("rows", document.get("selected_rows"))',
           'rows = document.get("rows")', (T + "test_hostile_inputs.py",)),
    Mutant("the closed-form seeds of ik ignore an identified base",
           "calibkit/kinematics/inverse.py",
           "                                   NominalFrames.of(robot.chain, model.values)"
           ".target(target),", "                                   target,",
           (T + "test_inverse_kinematics.py",)),
    Mutant("the closed-form seeds ignore a tool frame far from the nominal one",
           "calibkit/kinematics/inverse.py",
           "        return mapped if self.tool is None else mapped * self.tool",
           "        return mapped", (T + "test_inverse_kinematics.py",)),
    Mutant("a target pose with NaN or a scaled rotation accepted", "calibkit/arguments.py",
           "    if error > ROTATION_TOLERANCE or np.linalg.det(rotation) <= 0:",
           "    if False:", (T + "test_api_arguments.py",)),
    Mutant("RAPID names that clash accepted", "calibkit/export/rapid.py",
           "            if upper in used or target or upper in declared:",
           "            if False:", (T + "test_hostile_inputs.py",)),
    Mutant("a rank-deficient simulation set advises identify's options",
           "calibkit/simulation/monte_carlo.py", "    except RankDeficient as error:",
           "    except ZeroDivisionError as error:", (T + "test_simulate_robots.py",)),
    # 0.2.6
    Mutant("a measurement set aliases the caller's arrays", "calibkit/measurements.py",
           "        for name in _ARRAY_FIELDS:", "        for name in ():",
           (T + "test_api_arguments.py",)),
    Mutant("a transmission's <joint> hides the robot's joint from the checks",
           "calibkit/model/urdf_chain.py",
           '    elements = {e.get("name"): e for e in document.getroot().findall("joint")}',
           '    elements = {e.get("name"): e for e in document.getroot().iter("joint")}',
           (T + "test_hostile_inputs.py",)),
    Mutant("an inertial urdfdom drops is read as a massless link",
           "calibkit/dynamics/gravity.py", "        check_link_inertials(path)\n", "",
           (T + "test_gravity_torques.py",)),
    Mutant("a lost compliance row makes the joint rigid", "calibkit/io/parameters_csv.py",
           "    if missing and flag(\"complete\", complete):",
           "    if False:", (T + "test_compliance_outputs.py",)),
    Mutant("a small torque compared with a prismatic joint's force",
           "calibkit/identification/identifiability.py",
           "    largest = np.array([float(torque_rms[revolute == kind].max(initial=0.0))",
           "    largest = np.array([float(torque_rms.max(initial=0.0))",
           (T + "test_compliance_identification.py",)),
    Mutant("the torque rule moves marker offsets to N",
           "calibkit/identification/identifiability.py",
           "    negligible = compliance & {space.n_chain + j for j in np.flatnonzero(",
           "    negligible = {space.n_chain + j for j in np.flatnonzero(",
           (T + "test_compliance_identification.py",)),
    Mutant("the RAPID tool load's centre of mass left in the tip frame",
           "calibkit/export/rapid.py",
           "            cog, cog_from = m_to_mm(flange_T_tool.act(com_tip_m)), \"the payload's\"",
           "            cog, cog_from = m_to_mm(com_tip_m), \"the payload's\"",
           (T + "test_compliance_outputs.py",)),
    Mutant("relative mesh paths copied as they are", "calibkit/export/calibrated_urdf.py",
           "    relative_meshes = document.absolute_mesh_paths()", "    relative_meshes = 0",
           (T + "test_calibrated_urdf.py",)),
    Mutant("a chain no URDF copy can correct found only after the fit",
           "calibkit/api/calibration.py",
           "    check_urdf_writable(robot)  # before the fit, not when the result is saved\n",
           "", (T + "test_calibrated_urdf.py",)),
    Mutant("a stick figure's continuous joints written with infinite limits",
           "calibkit/model/urdf_writer.py",
           "    return float(np.clip(value, -CONTINUOUS_LIMIT_RAD, CONTINUOUS_LIMIT_RAD))",
           "    return float(value)", (T + "test_calibrated_urdf.py",)),
    Mutant("an output that is the folder of another is written",
           "calibkit/io/atomic.py", "            if target in other.parents:",
           "            if False:", (T + "test_outputs_atomic.py",)),
    Mutant("a replaced output gets the default permissions", "calibkit/io/atomic.py",
           "        return stat.S_IMODE(os.stat(target).st_mode) & 0o777  # not set-user-ID and "
           "the like",
           "        return new_mode", (T + "test_outputs_atomic.py",)),
    Mutant("SIGHUP left to its default", "calibkit/interruption.py",
           '                           signal.SIGHUP: "hung up"}', "                           }",
           (T + "test_hostile_inputs.py",)),
    Mutant("a huge input read whole", "calibkit/io/files.py",
           "    if size > MAX_INPUT_BYTES:", "    if False:", (T + "test_outputs_atomic.py",)),
    Mutant("a deviations file's compliances ignored", "calibkit/api/simulation.py",
           "    return replace(settings, stiffness_nm_per_rad=stiffness_from_compliances(",
           "    return replace(settings, stiffness_nm_per_rad=None and (",
           (T + "test_hostile_inputs.py",)),
    Mutant("simulate runs another robot than its settings'", "calibkit/workflows/simulate.py",
           "    elif not is_loaded_from(robot, settings.robot, settings.base, settings.tip):",
           "    elif False:", (T + "test_api_arguments.py",)),
    Mutant("a measured position 1e308 mm away accepted", "calibkit/measurements.py",
           "                           limit=MAX_DISTANCE_M / scale,",
           "                           limit=None,", (T + "test_hostile_inputs.py",)),
    Mutant("validation rows repeating selected joints go unnamed", "calibkit/api/calibration.py",
           "np.max(np.abs(identified - joints[i]), axis=1) <= REPEATED_JOINTS_TOLERANCE))",
           "np.max(np.abs(identified - joints[i]), axis=1) < 0.0))",
           (T + "test_calibrate.py",)),
    Mutant("PRESS marks a compliance without torque '-'", "calibkit/identification/stepwise.py",
           "    return StepwiseResult(_with_model_statuses(best, full), chosen, history)",
           "    return StepwiseResult(best, chosen, history)",
           (T + "test_compliance_identification.py",)),
    # 0.2.7
    Mutant("thesis marker offsets after the link parameters again",
           "calibkit/identification/models.py",
           "        order += markers + [i for link in links for i in _link_parameters("
           "space, link)]",
           "        order += [i for link in links for i in _link_parameters(space, link)] "
           "+ markers",
           (T + "test_identification.py",)),
    Mutant("complete-model check counts one parameter fewer",
           "calibkit/identification/adequacy.py",
           "    extra = rank - len(free)", "    extra = rank - len(free) - 1",
           (T + "test_model_adequacy.py",)),
    Mutant("IK drops a refinement that lands on another branch",
           "calibkit/kinematics/inverse.py",
           "            elsewhere.append((branch_number(landed, asked), result.q))",
           "            pass",
           (T + "test_inverse_kinematics.py",)),
    Mutant("a seeded IK returns the seed's refinement, not the nearest",
           "calibkit/kinematics/inverse.py",
           "                solutions.append((branch_of(ik, result.q), result.q))",
           "                return [(branch_of(ik, result.q), result.q)]",
           (T + "test_inverse_kinematics.py",)),
    Mutant("complete-model check re-fits the fixed parameters",
           "calibkit/identification/adequacy.py",
           "                  if i not in kept]", "                  ]",
           (T + "test_model_adequacy.py",)),
    Mutant("complete-model check without the noise floor",
           "calibkit/identification/adequacy.py",
           "            drop >= MATERIAL_RMS_FRACTION * self.noise_position_rms_mm",
           "            True", (T + "test_model_adequacy.py",)),
    Mutant("sigmas weighted along the robot's axes after a registration",
           "calibkit/identification/problem.py",
           "            r = (r.reshape(-1, 3) @ axes).ravel()  # each row vector v -> A^T v",
           "            pass", (T + "test_identification.py",)),
    Mutant("understated sigmas not warned of", "calibkit/identification/identify.py",
           "                or not UNDERSTATED_SIGMA_RATIO < indicator.ratio <= "
           "GROSS_MODEL_ERROR_RATIO:",
           "                or True:", (T + "test_identification.py",)),
    Mutant("a dominant pose not named", "calibkit/identification/identify.py",
           "        if per_pose[first] > DOMINANT_POSE_RATIO * per_pose[second]:",
           "        if False:", (T + "test_identification.py",)),
    Mutant("select blames the parameters' own joints", "calibkit/selection/select.py",
           "        if barely_moving:", "        if False:", (T + "test_selection.py",)),
    Mutant("ck.simulate does not read its deviations file", "calibkit/api/simulation.py",
           "        settings, true_values = deviations_of_file(settings, robot)",
           "        pass", (T + "test_api_arguments.py",)),
    Mutant("IK without the wrist mirror", "calibkit/kinematics/configuration.py",
           '    if "wrist" in crossed:', '    if "wrist" in crossed and False:',
           (T + "test_inverse_kinematics.py",)),
    Mutant("numerical IK not finished by MINPACK", "calibkit/kinematics/numerical.py",
           "        q, error = _polished(model, target, q)", "        pass",
           (T + "test_inverse_kinematics.py",)),
    Mutant("RAPID target prefix unchecked", "calibkit/export/rapid.py",
           "                not _is_identifier(f\"{self.target_prefix}1\") or \\",
           "                False or \\",
           (T + "test_api_arguments.py",)),
    Mutant("a zero sigma accepted", "calibkit/measurements.py",
           "        if value is not None and not np.all(value > 0):",
           "        if value is not None and not np.all(value >= 0):",
           (T + "test_api_arguments.py",)),
]


def _this_tree_first() -> dict[str, str]:
    """The environment with this tree first on PYTHONPATH: the tests' own subprocesses (the
    console script, interrupts, terminals) then import the mutated code too, also where the
    installed calibkit is another checkout (a clone beside an editable install)."""
    path = os.environ.get("PYTHONPATH")
    return {**os.environ, "PYTHONPATH": str(ROOT) + (os.pathsep + path if path else "")}


def run_one(mutant: Mutant, timeout_s: float) -> tuple[Mutant, str, float]:
    path = ROOT / mutant.path
    text = path.read_text()
    if text.count(mutant.original) != 1:
        return mutant, "stale (the original text is not found exactly once)", 0.0
    started = time.perf_counter()
    path.write_text(text.replace(mutant.original, mutant.mutated))
    try:
        process = subprocess.run(
            [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider",
             *mutant.tests], cwd=ROOT, capture_output=True, text=True, timeout=timeout_s,
            env=_this_tree_first())
        verdict = "killed" if process.returncode != 0 else "SURVIVED"
    except subprocess.TimeoutExpired:
        verdict = "killed (timeout)"
    finally:
        path.write_text(text)
    return mutant, verdict, time.perf_counter() - started


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default=None, help="run the mutants whose name contains it")
    parser.add_argument("--timeout", type=float, default=600.0)
    args = parser.parse_args()
    chosen = [m for m in MUTANTS if args.only is None or args.only in m.name]
    killed = 0
    # one at a time: mutants of the same file must not overlap
    with ThreadPoolExecutor(max_workers=1) as pool:
        for mutant, verdict, seconds in pool.map(lambda m: run_one(m, args.timeout), chosen):
            killed += verdict.startswith("killed")
            print(f"{verdict:>18}  {seconds:6.1f} s  {mutant.name} ({mutant.path})", flush=True)
    print(f"mutation score: {killed} of {len(chosen)} killed")
    return 0 if killed == len(chosen) else 1


if __name__ == "__main__":
    sys.exit(main())
