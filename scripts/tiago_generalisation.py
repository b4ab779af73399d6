"""TIAGo motion capture (real data): which model generalises to a session it has not seen.

The two sessions of ../shared/data/tiago_mocap (37 + 62 postures) are pooled, and split at
random into training and held-out postures: 10 splits with 37 training postures and 10 with 50
(split k of size n from numpy's default_rng(1000 n + k), fixed), plus the two day-to-day
splits (train 2021-11-30 / validate 2021-11-26, the worked example, and the reverse). On each,
the models below are fitted to marker 1 (BL) with the base frame and the marker unknown, as
in docs/tiago_mocap.md, and scored by the held-out RMS of |predicted - measured BL| (mm).
Printed per model: mean, median and worst over the 20 random splits, how often it validates
worse than the registration alone (base + marker, the start of every fit), how often it is
the best of the models, its fits that fail, and the two day splits. No choice here was tuned
on these numbers. (Pooled splits hold postures the other day repeats: optimistic for all
models alike.)
Usage: python scripts/tiago_generalisation.py [--data ../shared/data/tiago_mocap]
       [--json results.json]
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import time
from pathlib import Path

import numpy as np

import calibkit as ck
from calibkit.dynamics.setup import ComplianceSetup
from calibkit.errors import CalibkitError
from calibkit.identification.compliance import ComplianceOptions
from calibkit.identification.identify import IdentifyOptions

SESSIONS = ("qualisys_2021-11-30_static_postures.csv",
            "qualisys_2021-11-26_static_postures.csv")
SIZES = (37, 50)
SPLITS_PER_SIZE = 10
SIGMA_M = 0.3e-3
# (label, model, parameter selection, compliance)
MODELS = (("offsets", "offsets", "qr", False), ("complete", "complete", "qr", False),
          ("complete, PRESS", "complete", "press", False),
          ("offsets + compliance", "offsets", "qr", True),
          ("complete + compliance", "complete", "qr", True),
          ("complete, PRESS + compliance", "complete", "press", True))


def read_rows(path: Path) -> tuple[list[str], list[list[str]]]:
    with open(path, newline="") as stream:
        rows = list(csv.reader(stream))
    return rows[0], rows[1:]


def pooled(data: Path) -> tuple[list[str], list[list[str]], int]:
    """The columns both sessions have, their rows (first session first), and its row count."""
    first_header, first = read_rows(data / SESSIONS[0])
    second_header, second = read_rows(data / SESSIONS[1])
    columns = [c for c in first_header if c in second_header]
    pick = [[row[h.index(c)] for c in columns] for h, rows in
            ((first_header, first), (second_header, second)) for row in rows]
    return columns, pick, len(first)


def splits(count: int, first: int) -> dict[str, tuple[list[int], list[int]]]:
    """Training and held-out row indices of every split, by name."""
    found = {"day 11-30 -> 11-26": (list(range(first)), list(range(first, count))),
             "day 11-26 -> 11-30": (list(range(first, count)), list(range(first)))}
    for size in SIZES:
        for k in range(SPLITS_PER_SIZE):
            order = np.random.default_rng(1000 * size + k).permutation(count)
            found[f"n{size}_s{k}"] = (sorted(order[:size].tolist()), sorted(order[size:].tolist()))
    return found


def written(folder: Path, name: str, columns: list[str], rows: list[list[str]]) -> Path:
    path = folder / f"{name}.csv"
    text = io.StringIO()
    csv.writer(text, lineterminator="\n").writerows([columns, *rows])
    path.write_text(text.getvalue())
    return path


def held_out_rms(robot, train: Path, held_out: Path, model: str, selection: str,
                 compliance: bool) -> dict:
    measured = ck.read_measurements(train, robot, length_unit="m", sigma_position_m=SIGMA_M,
                                    markers=[1])
    validation = ck.read_measurements(held_out, robot, length_unit="m",
                                      sigma_position_m=SIGMA_M, markers=[1])
    options = IdentifyOptions(model=model, compliance=ComplianceOptions(
        "all", ComplianceSetup()) if compliance else ComplianceOptions())
    try:
        fit = ck.identify(robot, measured, options, validation=validation,
                          parameter_selection=selection, warn=False)
    except CalibkitError as error:
        return {"error": str(error)}
    return {"held_out_mm": fit.validation_rms()["position_mm"],
            "registration_mm": fit.validation_rms(before=True)["position_mm"],
            "parameters": len(fit.result.free)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    default = Path(__file__).resolve().parents[2] / "shared" / "data" / "tiago_mocap"
    parser.add_argument("--data", default=str(default))
    parser.add_argument("--json", default=None, help="write every fit's numbers here")
    parser.add_argument("--work", default="runs/tiago_generalisation",
                        help="folder for the split files")
    args = parser.parse_args()
    data, work = Path(args.data), Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    robot = ck.load_robot(str(data / "tiago_48_schunk.urdf"), base="base_link",
                          tip="wrist_ft_tool_link")
    columns, rows, first = pooled(data)
    results: dict[str, dict[str, dict]] = {}
    began = time.perf_counter()
    for name, (train_rows, held_rows) in splits(len(rows), first).items():
        train = written(work, f"{name.replace(' ', '_').replace('>', '')}_train", columns,
                        [rows[i] for i in train_rows])
        held = written(work, f"{name.replace(' ', '_').replace('>', '')}_held_out", columns,
                       [rows[i] for i in held_rows])
        results[name] = {label: held_out_rms(robot, train, held, model, selection, compliance)
                         for label, model, selection, compliance in MODELS}
        print(f"{name}: " + ", ".join(
            f"{label} {r['held_out_mm']:.2f}" if "held_out_mm" in r else f"{label} failed"
            for label, r in results[name].items()), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))
    random = [k for k in results if k.startswith("n")]
    print(f"\nheld-out BL RMS (mm) over {len(random)} random splits "
          f"({time.perf_counter() - began:.0f} s)")
    registration = [next(r["registration_mm"] for r in results[k].values()
                         if "registration_mm" in r) for k in random]
    print(f"{'model':<30}{'mean':>6}{'median':>8}{'worst':>7}{'> reg.':>8}{'best':>6}"
          f"{'failed':>8}{'11-30->11-26':>14}{'11-26->11-30':>14}")
    day_registration = [next(r["registration_mm"] for r in results[d].values()
                             if "registration_mm" in r)
                        for d in ("day 11-30 -> 11-26", "day 11-26 -> 11-30")]
    print(f"{'registration only':<30}{np.mean(registration):6.2f}{np.median(registration):8.2f}"
          f"{np.max(registration):7.2f}{'':>22}{day_registration[0]:14.2f}"
          f"{day_registration[1]:14.2f}")
    best = {k: min((r["held_out_mm"], label) for label, r in results[k].items()
                   if "held_out_mm" in r)[1] for k in random}
    for label, *_ in MODELS:
        fits = [results[k][label] for k in random]
        values = [f["held_out_mm"] for f in fits if "held_out_mm" in f]
        worse = sum(f["held_out_mm"] > f["registration_mm"] for f in fits if "held_out_mm" in f)
        days = [results[d][label].get("held_out_mm", float("nan"))
                for d in ("day 11-30 -> 11-26", "day 11-26 -> 11-30")]
        print(f"{label:<30}{np.mean(values):6.2f}{np.median(values):8.2f}{np.max(values):7.2f}"
              f"{worse:>8}{sum(best[k] == label for k in random):>6}"
              f"{len(fits) - len(values):>8}{days[0]:14.2f}{days[1]:14.2f}")


if __name__ == "__main__":
    main()
