"""Command line: ``warp-isph run | cases | usd-check | fmu``.

Exit codes: 0 success, 1 the run failed (blow-up, divergence; outputs kept),
2 bad input (case file, override, arguments), 130 interrupted.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from .errors import CaseError, SimulationError, WarpISPHError


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="warp-isph", description="Incompressible SPH sloshing on NVIDIA Warp")
    p.add_argument("--debug", action="store_true", help="show tracebacks and debug logging")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a case (built-in name or TOML path)")
    r.add_argument("case")
    r.add_argument("--out", default=None, help="output folder (default runs/<case name>)")
    r.add_argument("--device", default="cpu", help="cpu or cuda[:N] (default cpu)")
    r.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a case key, e.g. --set numerics.spacing=0.002 (repeatable)")
    r.add_argument("--usd", nargs="?", const="", default=None, metavar="PATH",
                   help="also write a USD animation (default DIR/animation.usdc)")
    r.add_argument("--no-progress", action="store_true")
    c = sub.add_parser("cases", help="list the built-in cases, or print one")
    c.add_argument("action", nargs="?", choices=["show"], default=None)
    c.add_argument("name", nargs="?")
    u = sub.add_parser("usd-check", help="validate a USD stage written by warp-isph and summarise it")
    u.add_argument("path")
    f = sub.add_parser("fmu", help="build an FMI 2.0 co-simulation FMU of a case")
    f.add_argument("case")
    f.add_argument("-o", "--output", default="tank.fmu")
    f.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    return p


def _cmd_cases(args) -> int:
    from .case import Case, builtin_cases

    cases = builtin_cases()
    if args.action == "show":
        if not args.name:
            raise CaseError("cases show: give a case name; built-in cases: " + ", ".join(sorted(cases)))
        if args.name not in cases:
            raise CaseError(f"unknown case {args.name!r}; built-in cases: {', '.join(sorted(cases))}")
        sys.stdout.write(cases[args.name].read_text())
        return 0
    for name, path in sorted(cases.items()):
        desc = Case.load(name).data["description"]
        print(f"{name:20s} {desc}")
    return 0


def _cmd_run(args) -> int:
    import warp as wp

    from .case import Case
    from .runner import run_case

    case = Case.load(args.case, args.overrides)
    out = Path(args.out) if args.out else Path("runs") / case.name
    try:
        device = wp.get_device(args.device)
    except (ValueError, RuntimeError) as exc:
        raise CaseError(f"--device {args.device}: {exc}; available: "
                        + ", ".join(str(d) for d in wp.get_devices())) from None
    writers = []
    if args.usd is not None:
        try:
            from warp_isph.adapters.usd import UsdWriter
        except ImportError as exc:
            raise CaseError(f"--usd: {exc}") from None
        usd_path = Path(args.usd) if args.usd else out / "animation.usdc"
        out.mkdir(parents=True, exist_ok=True)
        writers.append(UsdWriter(usd_path))
    summary = run_case(case, out, device=device, writers=writers,
                       progress=None if not args.no_progress else False)
    print(f"{summary['status']}: {case.name}, {summary['fluid_particles']} fluid particles, "
          f"{summary['steps']} steps, t = {summary['simulated_time_s']:.4g} s, "
          f"wall {summary['wall_time_s']:.1f} s -> {out}")
    if "period_check" in summary:
        pc = summary["period_check"]
        print(f"period {pc['period_fit_s']:.5f} s (third order {pc['period_third_order_s']:.5f} s, "
              f"{100 * pc['period_error_vs_third_order']:+.2f} %), amplitude ratio per period "
              f"{pc['amplitude_ratio_per_period']:.4f}, max volume change {100 * summary['max_volume_change']:.2f} %")
    if summary["status"] == "failed":
        print(f"error: {summary['reason']} (outputs so far kept in {out})", file=sys.stderr)
        return 1
    if summary["status"] == "interrupted":
        print(f"interrupted: {summary['reason']} (outputs kept in {out})", file=sys.stderr)
        return 130
    return 0


def _cmd_usd_check(args) -> int:
    try:
        from warp_isph.adapters.usd import check_stage
    except ImportError as exc:
        raise CaseError(f"usd-check: {exc}") from None
    if not Path(args.path).exists():
        raise CaseError(f"usd-check: {args.path}: no such file")
    res = check_stage(args.path)
    for k, v in res.items():
        if k != "errors":
            print(f"{k}: {v}")
    for e in res.get("errors", []):
        print(f"error: {e}", file=sys.stderr)
    return 1 if res.get("errors") else 0


def _cmd_fmu(args) -> int:
    try:
        from warp_isph.adapters.fmi import build_fmu
    except ImportError as exc:
        raise CaseError(f"fmu: {exc}") from None
    path = build_fmu(args.case, args.output, args.overrides)
    print(f"wrote {path}")
    return 0


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    import warp as wp

    wp.config.log_level = wp.LOG_INFO if args.debug else wp.LOG_WARNING
    logging.basicConfig(level=logging.DEBUG if args.debug else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    commands = {"run": _cmd_run, "cases": _cmd_cases, "usd-check": _cmd_usd_check, "fmu": _cmd_fmu}
    try:
        return commands[args.command](args)
    except CaseError as exc:
        if args.debug:
            raise
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except SimulationError as exc:
        if args.debug:
            raise
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except WarpISPHError as exc:
        if args.debug:
            raise
        print(f"error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
