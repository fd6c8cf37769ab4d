"""The flags that say how to read a trial, shared by ``imugait validate`` and ``imugait solve``.

Both commands must read a file the same way: a raw recording that ``validate`` accepts with
``--sampling-rate-hz`` and ``--movement`` has to be solvable with the same flags.
"""

from __future__ import annotations

import sys


def add_trial_arguments(parser, *, subject_help: str = "(overrides the file)") -> None:
    parser.add_argument("--height-m", type=float, help=f"body height, m {subject_help}")
    parser.add_argument("--mass-kg", type=float, help=f"body mass, kg {subject_help}")
    parser.add_argument("--movement", choices=("walking", "running"), help="walking or running (overrides the file)")
    parser.add_argument("--subject-code", help="pseudonymous subject code")
    parser.add_argument("--sampling-rate-hz", type=float, help="for raw CSV without a time column")


def read_trial_from_args(path, args):
    """``read_trial`` with the flags of ``add_trial_arguments``; raises TrialError or OSError."""
    from solver.trials import read_trial

    return read_trial(path, height_m=args.height_m, mass_kg=args.mass_kg, movement=args.movement,
                      subject_code=args.subject_code, sampling_rate_hz=args.sampling_rate_hz)


def print_trial_errors(name: str, errors: list[dict], file=None) -> None:
    """Every problem on its own line, with the field or row it is about and the hint (to stderr)."""
    file = file or sys.stderr  # looked up at the call, so that a replaced sys.stderr is used
    print(f"{name}: {len(errors)} problem(s)", file=file)
    for e in errors:
        where = " ".join(p for p in (e.get("field") and f"[{e['field']}]",
                                     e.get("row") is not None and f"row {e['row']}") if p)
        print(f"  - {where + ': ' if where else ''}{e['message']}", file=file)
        if e.get("hint"):
            print(f"    hint: {e['hint']}", file=file)
