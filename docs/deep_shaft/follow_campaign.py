"""AFODST's deep-shaft campaign grid with the opt-in "follow" step-1 split (k_cm = 0.2 1/s):
`python docs/deep_shaft/follow_campaign.py [CSV]` (~10 min on one core). The same grid, seeds
and per-operation gains as `hoist-twin campaign --preset deep-shaft --controllers afodst`, each
operation's resolved AFODST gains given step1_split = "follow"; prints one line per case
(docs/deep_shaft.md, "An opt-in step-1 variant")."""

import dataclasses
import sys

from twin.io.cli import build_parser, spec_from_args
from twin.studies.campaign import resolve_gains, run_campaign
from twin.studies.executors import make_executor


def main(csv_path: str | None = None) -> None:
    args = build_parser().parse_args(["campaign", "--preset", "deep-shaft",
                                      "--controllers", "afodst"])
    spec = spec_from_args(args)
    follow = {key: dataclasses.replace(g, dsc=dataclasses.replace(
                  g.dsc, step1_split="follow", common_mode_rate=0.2))
              for key, g in resolve_gains(spec).items()}
    with make_executor(None, 1) as ex:
        rows = run_campaign(spec, ex, csv_path, gains=follow)
    for r in rows:
        print(r["operation"], r["kind"], r["side"], r["magnitude"], r["onset_s"],
              f"{float(r['max_ratio']):.2%}", r["within_regulation"])


if __name__ == "__main__":
    main(*sys.argv[1:2])
