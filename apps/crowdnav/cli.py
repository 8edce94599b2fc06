"""`crowdnav` command line. Each subcommand is a thin wrapper around a library function.

    crowdnav export OUT.json [--family doorway] [--humans 3] [--human-model orca] ...
    crowdnav scenarios list | save NAME OUT.json
    crowdnav metrics RECORD.json [--json]
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from collections.abc import Callable, Sequence

log = logging.getLogger("crowdnav")

Subcommand = Callable[[argparse._SubParsersAction], None]


def _cmd_export(args: argparse.Namespace) -> int:
    from crowdnav.sim.recording import export_episode

    record = export_episode(
        args.out, family=args.family, humans=args.humans, human_model=args.human_model,
        split=args.split, scenario=args.scenario, policy=args.policy, seed=args.seed,
    )  # fmt: skip
    print(json.dumps({"file": args.out, "steps": record.n_steps}))
    return 0


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from crowdnav.sim.scenarios import get_scenario_set, list_scenario_sets

    if args.action == "list":
        for name in list_scenario_sets():
            print(name)
        return 0
    if not args.name or not args.out:
        print("crowdnav: error: 'scenarios save' needs NAME and OUT", file=sys.stderr)
        return 2
    path = get_scenario_set(args.name).save(args.out)
    print(json.dumps({"file": str(path), "set": args.name}))
    return 0


def _cmd_metrics(args: argparse.Namespace) -> int:
    from crowdnav.sim.metrics import episode_metrics
    from crowdnav.sim.record import EpisodeRecord

    metrics = episode_metrics(EpisodeRecord.load(args.record)).as_dict()
    if args.json:
        print(json.dumps(metrics))
    else:
        for key, value in metrics.items():
            print(f"{key:22s} {value}")
    return 0


def _add_sim_commands(sub: argparse._SubParsersAction) -> None:
    e = sub.add_parser("export", help="run one episode with a trivial policy, write its record")
    e.add_argument("out")
    e.add_argument("--family", default="doorway", help="doorway | circle_crossing | ...")
    e.add_argument("--humans", type=int, default=3)
    e.add_argument("--human-model", default="orca", choices=["orca", "sfm"])
    e.add_argument("--split", default="test", choices=["test", "val", "train"])
    e.add_argument("--scenario", type=int, default=0)
    e.add_argument("--policy", default="go_straight")
    e.add_argument("--seed", type=int, default=None)
    e.set_defaults(func=_cmd_export)
    s = sub.add_parser("scenarios", help="list scenario sets or save one as JSON")
    s.add_argument("action", choices=["list", "save"])
    s.add_argument("name", nargs="?")
    s.add_argument("out", nargs="?")
    s.set_defaults(func=_cmd_scenarios)
    m = sub.add_parser("metrics", help="metrics of an EpisodeRecord JSON file")
    m.add_argument("record")
    m.add_argument("--json", action="store_true")
    m.set_defaults(func=_cmd_metrics)


#: Subcommand groups; other modules (planners, experiments) append their own adders here.
SUBCOMMANDS: list[Subcommand] = [_add_sim_commands]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="crowdnav", description="SICNav crowd navigation")
    parser.add_argument("-v", "--verbose", action="store_true", help="log to stderr")
    sub = parser.add_subparsers(dest="command", required=True)
    for add in SUBCOMMANDS:
        add(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING, stream=sys.stderr,
        format="%(levelname)s %(name)s: %(message)s",
    )  # fmt: skip
    try:
        return int(args.func(args))
    except (ValueError, FileNotFoundError) as exc:  # library errors derive from ValueError
        print(f"crowdnav: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
