"""How well the protocol separates gross annotator errors from normal jitter, on synthetic cases.

    python -m annotations.evaluate_protocol --cases 10 --seed 100

For each case: ``generate_case`` makes a run with ground-truth tip boxes,
``simulate_annotators`` two readers whose departures from plain jitter are recorded as
events (missed frames, gross errors); the protocol then compares the two readings of
every frame. Printed per case and in total:

* gross recall: frames with an injected gross error that the protocol flags (the goal
  is at least 0.98);
* missed recall: frames one reader skipped that are flagged;
* clean flagged: frames where both readers were within their normal jitter (no event)
  that are flagged anyway (the goal is at most 5 %);
* centre error to the ground truth (mean, px) of the consensus box and of each reader
  alone, over the confirmed frames (the consensus should be the closest).

A frame is *flagged* when its severity is above 0 (it enters the review queue).
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass

from annotations.protocol import CONFIRMED, Thresholds, compare_sequence
from annotations.readings import Reading


@dataclass(frozen=True)
class CaseEvaluation:
    name: str
    frames: int
    pixel_spacing_mm: float | None
    gross_frames: int
    gross_flagged: int
    missed_frames: int
    missed_flagged: int
    clean_frames: int
    clean_flagged: int
    confirmed: int
    consensus_error_px: float
    a_error_px: float
    b_error_px: float

    @property
    def gross_recall(self) -> float:
        return self.gross_flagged / self.gross_frames if self.gross_frames else math.nan

    @property
    def clean_flag_rate(self) -> float:
        return self.clean_flagged / self.clean_frames if self.clean_frames else math.nan


def readings_from_simulation(simulated) -> dict[int, Reading]:
    """One annotator's simulated readings as the LabelMe reader would give them."""
    readings = {}
    for frame, box in simulated.boxes.items():
        readings[frame] = Reading(frame, f"annotator_{simulated.annotator}/frame_{frame:04d}.json", f"{frame}", (box,))
    for frame, representation in simulated.missed.items():
        if representation == "no_tip_shape":  # a file without a tip; "no_file" leaves no reading
            readings[frame] = Reading(frame, f"annotator_{simulated.annotator}/frame_{frame:04d}.json", f"{frame}", ())
    return readings


def evaluate_case(case, simulated: dict, events, thresholds: Thresholds, *, use_spacing: bool = True) -> CaseEvaluation:
    """Compare the protocol's flags on one synthetic case with the events injected into it."""
    spacing = case.pixel_spacing_mm if use_spacing else None
    comparisons = compare_sequence(
        len(case.boxes), readings_from_simulation(simulated["a"]), readings_from_simulation(simulated["b"]), thresholds,
        height=case.size, width=case.size, pixel_spacing_mm=spacing,
    )
    gross = {event.frame for event in events if event.kind == "gross_error"}
    missed = {event.frame for event in events if event.kind == "missed"} - gross
    clean = set(range(len(comparisons))) - gross - missed
    flagged = {item.frame for item in comparisons if item.severity > 0}
    errors = {"consensus": [], "a": [], "b": []}
    for item in comparisons:
        if item.status != CONFIRMED:
            continue
        truth = case.boxes[item.frame]
        errors["consensus"].append(item.consensus.center_distance(truth))
        errors["a"].append(item.a.center_distance(truth))
        errors["b"].append(item.b.center_distance(truth))

    def mean(values):
        return sum(values) / len(values) if values else math.nan

    return CaseEvaluation(
        name=case.name,
        frames=len(comparisons),
        pixel_spacing_mm=spacing,
        gross_frames=len(gross),
        gross_flagged=len(gross & flagged),
        missed_frames=len(missed),
        missed_flagged=len(missed & flagged),
        clean_frames=len(clean),
        clean_flagged=len(clean & flagged),
        confirmed=len(errors["consensus"]),
        consensus_error_px=mean(errors["consensus"]),
        a_error_px=mean(errors["a"]),
        b_error_px=mean(errors["b"]),
    )


def evaluate(cases: int, seed: int, frames: int, thresholds: Thresholds, *, use_spacing: bool = True,
             progress=None) -> list[CaseEvaluation]:
    from annotations.synthetic import generate_case
    from annotations.synthetic.annotators import simulate_annotators

    results = []
    for number in range(cases):
        case_seed = seed + number
        case = generate_case(case_seed, frames=frames)
        simulated, events = simulate_annotators(case, case_seed)
        results.append(evaluate_case(case, simulated, events, thresholds, use_spacing=use_spacing))
        if progress:
            progress(results[-1])
    return results


def total(results: list[CaseEvaluation]) -> CaseEvaluation:
    confirmed = sum(r.confirmed for r in results)

    def weighted(attribute):
        pairs = [(getattr(r, attribute), r.confirmed) for r in results if r.confirmed]
        return sum(v * n for v, n in pairs) / confirmed if confirmed else math.nan

    return CaseEvaluation(
        name="total", frames=sum(r.frames for r in results), pixel_spacing_mm=None,
        gross_frames=sum(r.gross_frames for r in results), gross_flagged=sum(r.gross_flagged for r in results),
        missed_frames=sum(r.missed_frames for r in results), missed_flagged=sum(r.missed_flagged for r in results),
        clean_frames=sum(r.clean_frames for r in results), clean_flagged=sum(r.clean_flagged for r in results),
        confirmed=confirmed, consensus_error_px=weighted("consensus_error_px"), a_error_px=weighted("a_error_px"),
        b_error_px=weighted("b_error_px"),
    )


HEADER = (f"{'case':<16} {'frames':>6} {'mm/px':>7} {'gross':>9} {'recall':>7} {'missed':>9} {'clean flag':>12} "
          f"{'rate':>6} {'confirmed':>9} {'err cons':>9} {'err A':>7} {'err B':>7}")


def row(result: CaseEvaluation) -> str:
    spacing = "-" if result.pixel_spacing_mm is None else f"{result.pixel_spacing_mm:.4f}"
    return (f"{result.name:<16} {result.frames:>6} {spacing:>7} {result.gross_flagged:>4}/{result.gross_frames:<4} "
            f"{result.gross_recall:>7.3f} {result.missed_flagged:>4}/{result.missed_frames:<4} "
            f"{result.clean_flagged:>5}/{result.clean_frames:<6} {result.clean_flag_rate:>6.3f} {result.confirmed:>9} "
            f"{result.consensus_error_px:>9.3f} {result.a_error_px:>7.3f} {result.b_error_px:>7.3f}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m annotations.evaluate_protocol", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cases", type=int, default=10, help="number of synthetic cases (default 10)")
    parser.add_argument("--seed", type=int, default=100, help="seed of the first case; case k uses seed + k (default 100)")
    parser.add_argument("--frames", type=int, default=90, help="frames per case (default 90)")
    parser.add_argument("--ignore-spacing", action="store_true",
                        help="judge centre distances in px (as for uncalibrated sources) instead of mm")
    for name, value in Thresholds().to_dict().items():
        if name == "reference_size":
            continue
        parser.add_argument(f"--{name.replace('_', '-')}", type=float, default=None, help=f"threshold (default {value})")
    args = parser.parse_args(argv)
    names = [n for n in Thresholds().to_dict() if n != "reference_size"]
    thresholds = Thresholds.from_options({name: getattr(args, name) for name in names})
    print("thresholds:", ", ".join(f"{k}={v}" for k, v in thresholds.to_dict().items()))
    print(f"centre distance judged in {'px' if args.ignore_spacing else 'mm (the synthetic runs are calibrated)'}")
    print(HEADER)
    results = evaluate(args.cases, args.seed, args.frames, thresholds, use_spacing=not args.ignore_spacing,
                       progress=lambda result: print(row(result), flush=True))
    summary = total(results)
    print(row(summary))
    goals = {
        "gross recall >= 0.98": summary.gross_recall >= 0.98,
        "clean frames flagged <= 5%": summary.clean_flag_rate <= 0.05,
        "consensus closer to the truth than A and than B": summary.consensus_error_px < min(summary.a_error_px, summary.b_error_px),
    }
    for goal, met in goals.items():
        print(f"{'met ' if met else 'MISSED'} {goal}")
    return 0 if all(goals.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
