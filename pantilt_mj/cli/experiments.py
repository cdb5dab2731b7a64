"""``pantilt-mj experiments``: the docs' experiments: list, run (store results), render the docs, verify."""

from __future__ import annotations

import argparse
import sys
import time

from .common import POSITIVE_INT, SECONDS, add_command, progress_flag

#: verify's default time budget, s (on 2 cores: CI's share for it)
BUDGET_S = 240.0


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    s = add_command(subparsers, "experiments", "the docs' experiments: run, render, verify (docs/experiments.md)",
                    "Every figure README.md and docs/ quote is an experiment with stored results (results/NAME.json). "
                    "'run' regenerates results, 'render' writes the docs' generated blocks from them (--check: "
                    "compare instead), 'verify' reruns a stratified sample of stored rows and requires each to "
                    "equal the stored one to the bit, and names stale results. Needs the source checkout.", run)
    sub = s.add_subparsers(dest="action", required=True, metavar="ACTION")
    sub.add_parser("list", help="every experiment: its name, rows, markers, whether its result is current",
                   description="List the experiments with their stored rows and whether each is current.")
    r = sub.add_parser("run", help="run experiments and store their results (results/NAME.json)",
                       description="Run the named experiments (or --all) and write results/NAME.json for each.")
    r.add_argument("names", nargs="*", metavar="NAME", help="experiments to run (pantilt-mj experiments list)")
    r.add_argument("--all", action="store_true", help="every experiment but the measured ones (timings: name them), about 40 min on 2 cores")
    r.add_argument("--stale", action="store_true", help="every experiment whose result is stale or missing")
    r.add_argument("--workers", type=POSITIVE_INT, metavar="W",
                   help="local worker processes (default: one per core; 1: in this process)")
    r.add_argument("--scheduler", metavar="ADDRESS", help="submit to a running Dask scheduler, tcp://HOST:PORT")
    progress_flag(r)
    d = sub.add_parser("render", help="write the docs' generated blocks from the stored results",
                       description="Write every generated block of README.md and docs/ (and the pictures) from "
                                   "results/; --check compares instead (exit 1 with a diff on a difference).")
    d.add_argument("names", nargs="*", metavar="NAME", help="only these experiments' blocks (default: all)")
    d.add_argument("--check", action="store_true", help="compare without writing; exit 1 on a difference")
    v = sub.add_parser("verify", help="rerun a stratified sample of stored rows, each equal to the bit",
                       description="Rerun a sample of each stored result's rows (every scenario x variant "
                                   "before any second seed; the sample moves with the commit) within a time "
                                   "budget; exit 1 if a row differs or a result is stale.")
    v.add_argument("names", nargs="*", metavar="NAME", help="experiments to verify (default: all)")
    v.add_argument("--budget", type=SECONDS, default=BUDGET_S, metavar="S",
                   help=f"wall-time budget, s (default {BUDGET_S:g})")
    v.add_argument("--workers", type=POSITIVE_INT, metavar="W", help="worker processes (default: one per core)")
    v.add_argument("--scheduler", metavar="ADDRESS", help="rerun on a running Dask scheduler")
    v.add_argument("--seed", type=int, metavar="N", help="sample seed (default: the commit's number)")
    v.add_argument("--match", metavar="TEXT", help="only rows whose id contains TEXT (e.g. '/pd')")
    progress_flag(v)


def _names(cat: dict, names: list[str]) -> list[str]:
    from ..errors import UserError

    unknown = [n for n in names if n not in cat]
    if unknown:
        raise UserError(f"no experiment named {unknown[0]!r} (pantilt-mj experiments list: {', '.join(cat)})")
    return list(dict.fromkeys(names)) or list(cat)


def run(args: argparse.Namespace) -> int:
    from ..experiments import catalog
    from ..experiments.results import checkout_root

    root = checkout_root()
    cat = catalog()
    return {"list": _list, "run": _run, "render": _render, "verify": _verify}[args.action](args, cat, root)


def _list(_args: argparse.Namespace, cat: dict, root) -> int:  # noqa: ANN001 - Path
    from ..experiments.results import load, stale_reasons

    for name, exp in cat.items():
        stored = load(name, root)
        why = stale_reasons(exp, stored, root)
        rows = len(stored["rows"]) if stored else 0
        state = "current" if not why else f"STALE: {why[0]}"
        print(f"{name:22s} {rows:5d} rows  {state}")
        print(f"{'':22s} {exp.what}"[:100])
    return 0


def _run(args: argparse.Namespace, cat: dict, root) -> int:  # noqa: ANN001
    from ..errors import UserError
    from ..experiments.execute import execute
    from ..experiments.results import load, save, stale_reasons

    if args.all or args.stale:  # measured experiments (timings) only when named
        names = [n for n, e in cat.items() if not e.measured and (args.all or stale_reasons(e, load(n, root), root))]
    elif args.names:
        names = _names(cat, args.names)
    else:
        raise UserError("experiments run: name one or more experiments, or --all, or --stale")
    t_all = time.perf_counter()
    for name in names:
        exp = cat[name]
        t0 = time.perf_counter()

        def ex(jobs: list[dict], _n: str = name) -> list[dict]:
            return execute(jobs, workers=args.workers, scheduler=args.scheduler,
                           progress=not args.no_progress, label=_n)

        rows = exp.produce(ex) if exp.produce is not None else ex(exp.jobs())
        wall = time.perf_counter() - t0
        path = save(exp, rows, wall, root)
        print(f"{name}: {len(rows)} rows in {wall:.0f} s: {path.relative_to(root)}", flush=True)
    print(f"experiments run: {len(names)} experiment(s) in {time.perf_counter() - t_all:.0f} s; "
          "now: pantilt-mj experiments render", file=sys.stderr)
    return 0


def _render(args: argparse.Namespace, cat: dict, root) -> int:  # noqa: ANN001
    from ..experiments.docs import render_all
    from ..experiments.results import load_all

    only = _names(cat, args.names) if args.names else None
    done = render_all(cat, load_all(list(cat), root), root, check=args.check, only=only)
    if args.check:
        for rel, diff in done.diffs.items():
            print(diff)
        if done.diffs:
            print(f"experiments render --check: {len(done.diffs)} file(s) quote figures that the stored results "
                  "no longer give; run pantilt-mj experiments render", file=sys.stderr)
            return 1
        print("experiments render --check: every generated block matches the stored results")
        return 0
    for rel in done.written:
        print(f"wrote {rel}")
    return 0


def _verify(args: argparse.Namespace, cat: dict, root) -> int:  # noqa: ANN001
    import os

    from ..experiments.results import load
    from ..experiments.verify import verify

    names = _names(cat, args.names)
    workers = args.workers or os.cpu_count() or 1
    t0 = time.perf_counter()
    v = verify(cat, names, root, args.budget, workers, args.scheduler, args.seed, args.match,
               progress=not args.no_progress)
    for name in names:
        if cat[name].measured:
            meta = load(name, root)
            when = f"{meta['created'][:10]} on {meta['commit']}" if meta else "never"
            print(f"{name}: measured ({when}), not rerun")
        elif name in v.stale:
            print(f"{name}: STALE ({'; '.join(v.stale[name])}): pantilt-mj experiments run {name}")
        elif name in v.mismatches:
            bad = v.mismatches[name]
            print(f"{name}: {len(bad)} of {v.checked[name][0]} rerun rows differ from the stored ones:")
            for rid, key, old, new in bad[:5]:
                print(f"  {rid}: {key}: stored {old!r}, rerun {new!r}"[:200])
        else:
            k, n = v.checked.get(name, (0, 0))
            print(f"{name}: {k} of {n} rows rerun, each equal to the stored row")
    rerun = sum(k for k, _ in v.checked.values())
    print(f"experiments verify: {rerun} rows in {time.perf_counter() - t0:.0f} s "
          f"(budget {args.budget:g} s); {'ok' if v.ok else 'FAILED'}", file=sys.stderr)
    return 0 if v.ok else 1
