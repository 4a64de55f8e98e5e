"""Command line: ``warp-isph run | resume | cases | usd-check | fmu | sweep | rom``.

Exit codes: 0 success, 1 the run failed (blow-up, divergence; outputs kept),
2 bad input (case file, override, arguments, checkpoint), 130 interrupted
(Ctrl-C / SIGTERM; a checkpoint is written, ``warp-isph resume DIR`` goes on).
Errors are one line on stderr; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
from pathlib import Path
from typing import Sequence

from .errors import CaseError, SimulationError, WarpISPHError

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


def _parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help="show tracebacks and debug logging")
    p = argparse.ArgumentParser(prog="warp-isph", description="Incompressible SPH sloshing on NVIDIA Warp",
                                parents=[common])
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a case (built-in name or TOML path)", parents=[common])
    r.add_argument("case")
    r.add_argument("--out", default=None, help="output folder (default runs/<case name>)")
    r.add_argument("--device", default="cpu", help="cpu or cuda[:N] (default cpu)")
    r.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a case key, e.g. --set numerics.spacing=0.002 (repeatable)")
    r.add_argument("--usd", nargs="?", const="", default=None, metavar="PATH",
                   help="also write a USD animation (default DIR/animation.usdc)")
    r.add_argument("--usd-color", choices=["pressure", "speed", "none"], default="pressure",
                   help="colour the USD fluid by pressure (0 to rho g H, viridis; default), by speed in the "
                        "tank frame (0 to sqrt(g H)) or not")
    r.add_argument("--usd-fps", type=float, default=24.0,
                   help="the stage's playback frames per second (default 24; a stage second is a simulated one)")
    r.add_argument("--usd-surface", action="store_true",
                   help="also write the free surface as a mesh per frame (/World/Tank/FreeSurface; "
                        "implies --usd)")
    r.add_argument("--checkpoint-every", type=float, default=None, metavar="SECONDS",
                   help="write DIR/checkpoint.npz every SECONDS of simulated time (Ctrl-C and SIGTERM "
                        "always write one); continue with warp-isph resume DIR")
    r.add_argument("--no-movie", action="store_true",
                   help="no DIR/animation.mp4 (.gif without imageio-ffmpeg; written by default when "
                        "matplotlib is installed)")
    r.add_argument("--overwrite", action="store_true",
                   help="start again in a folder that holds an unfinished run's checkpoint (it is deleted)")
    r.add_argument("--threads", type=int, default=None, metavar="N",
                   help="CPU threads of the particle passes (numerics.threads; 0 = every CPU, the default)")
    r.add_argument("--no-progress", action="store_true")
    s = sub.add_parser("resume", help="continue an interrupted or failed run from DIR/checkpoint.npz",
                       parents=[common])
    s.add_argument("dir")
    s.add_argument("--device", default=None, help="cpu or cuda[:N] (default: the checkpoint's)")
    s.add_argument("--usd", default=None, metavar="PATH",
                   help="write the frames from the checkpoint on to a new USD stage")
    s.add_argument("--checkpoint-every", type=float, default=None, metavar="SECONDS",
                   help="checkpoint interval [s] (default: the run's)")
    s.add_argument("--no-progress", action="store_true")
    c = sub.add_parser("cases", help="list the built-in cases, or print one", parents=[common])
    c.add_argument("action", nargs="?", choices=["show"], default=None)
    c.add_argument("name", nargs="?")
    u = sub.add_parser("usd-check", help="validate a USD stage written by warp-isph and summarise it",
                       parents=[common])
    u.add_argument("path")
    f = sub.add_parser("fmu", help="build an FMI 2.0 co-simulation FMU of a case (or of a ROM)", parents=[common])
    f.add_argument("case", nargs="?", default=None)
    f.add_argument("--rom", default=None, metavar="ROM_JSON", help="build the reduced-order tank's FMU "
                   "(numpy only) from the rom.json of warp-isph rom")
    f.add_argument("-o", "--output", default="tank.fmu")
    f.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    o = sub.add_parser("rom", help="identify a reduced-order tank (mass-spring-damper modes) from SPH runs",
                       parents=[common])
    o.add_argument("case")
    o.add_argument("--out", required=True)
    o.add_argument("--modes", type=int, default=3)
    o.add_argument("--dof", choices=["surge", "sway"], default=None, help="3D tanks: the direction (default surge)")
    o.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    og = o.add_mutually_exclusive_group()
    og.add_argument("--workers", type=int, default=None)
    og.add_argument("--scheduler", default=None, metavar="ADDRESS")
    o.add_argument("--device", default="cpu")
    o.add_argument("--no-progress", action="store_true")
    w = sub.add_parser("sweep", help="run a case over a grid of parameters on a Dask cluster", parents=[common])
    w.add_argument("case")
    w.add_argument("--vary", action="append", default=[], metavar="KEY=V1,V2|KEY=START:STOP:N",
                   help="a varied key and its values (repeatable; the grid is their product)")
    w.add_argument("--zip", action="store_true", help="vary the lists side by side instead of their product")
    w.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    w.add_argument("--out", required=True, help="the sweep's folder (one subfolder per point)")
    g = w.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=None, help="local worker processes (default: one per core)")
    g.add_argument("--scheduler", default=None, metavar="ADDRESS", help="an existing dask scheduler, tcp://HOST:PORT")
    w.add_argument("--device", default="cpu", help="cpu or cuda[:N] on the workers (default cpu)")
    w.add_argument("--steady-periods", type=int, default=3,
                   help="forcing periods the load amplitudes are fitted over (default 3)")
    w.add_argument("--no-progress", action="store_true")
    return p


def _cmd_cases(args) -> int:
    from .case import Case, builtin_cases

    cases = builtin_cases()
    if args.action == "show":
        if not args.name:
            raise CaseError("cases show: give a case name; allowed: " + ", ".join(sorted(cases)))
        if args.name not in cases:
            raise CaseError(f"cases show: {args.name!r} is not a built-in case; allowed: {', '.join(sorted(cases))}")
        sys.stdout.write(cases[args.name].read_text())
        return EXIT_OK
    for name, path in sorted(cases.items()):
        desc = Case.load(name).data["description"]
        print(f"{name:20s} {desc}")
    return EXIT_OK


def _device(name):
    import warp as wp

    try:
        return wp.get_device(name)
    except (ValueError, RuntimeError) as exc:
        raise CaseError(f"--device {name}: {exc}; allowed: "
                        + ", ".join(str(d) for d in wp.get_devices())) from None


def _out_dir(path: Path) -> Path:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CaseError(f"--out {path}: cannot create the folder ({exc.strerror or exc}); "
                        "allowed: a writable folder") from None
    return path


def _usd_writer(path: Path, color: str = "pressure", fps: float = 24.0, surface: bool = False):
    try:
        from warp_isph.adapters.usd import UsdWriter

        # pxr is imported here: a missing usd-core raises ImportError
        return UsdWriter(path, color_by=None if color == "none" else color, playback_fps=fps, surface=surface)
    except ImportError as exc:
        raise CaseError(f"--usd: {exc}; allowed: install usd-core (pip install warp-isph[usd])") from None


def _report(summary: dict, name: str, out: Path) -> int:
    print(f"{summary['status']}: {name}, {summary['fluid_particles']} fluid particles, "
          f"{summary['steps']} steps, t = {summary['simulated_time_s']:.4g} s, "
          f"wall {summary['wall_time_s']:.1f} s -> {out}")
    if "sloshing_fit" in summary:
        sf = summary["sloshing_fit"]
        print(f"free sloshing, fitted on {sf['measure']}: period {sf['period_s']:.5f} s (third order "
              f"{sf['period_third_order_s']:.5f} s, {100 * sf['period_error_vs_third_order']:+.2f} %), amplitude "
              f"loss {100 * sf['amplitude_loss_per_period']:.2f} % per period, max volume change "
              f"{100 * summary['max_volume_change']:.2f} %")
        for name, pf in sf["probes"].items():
            print(f"  probe {name}: period {pf['period_s']:.5f} s, loss {100 * pf['amplitude_loss_per_period']:.2f} "
                  "% per period")
    if summary["status"] == "failed":
        print(f"error: {summary['reason']} (outputs so far kept in {out})", file=sys.stderr)
        return EXIT_FAILED
    if summary["status"] == "interrupted":
        print(f"interrupted: {summary['reason']}", file=sys.stderr)
        return EXIT_INTERRUPTED
    return EXIT_OK


def _cmd_run(args) -> int:
    from .case import Case
    from .runner import _check_every, run_case

    threads = [] if args.threads is None else [f"numerics.threads={args.threads}"]
    case = Case.load(args.case, [*args.overrides, *threads])
    every = _check_every(args.checkpoint_every)
    out = Path(args.out) if args.out else Path("runs") / case.name
    device = _device(args.device)
    _out_dir(out)
    _refuse_unfinished(out, args.overwrite)
    writers = []
    if args.usd is None and args.usd_surface:
        args.usd = ""                       # --usd-surface asks for a stage: the default one
    if args.usd is not None:
        writers.append(_usd_writer(Path(args.usd) if args.usd else out / "animation.usdc", args.usd_color,
                                   args.usd_fps, args.usd_surface))
    if not args.no_movie and _has_matplotlib():
        from .movie import MovieWriter, movie_name

        writers.append(MovieWriter(out / movie_name(), rho=case.data["fluid"]["density"],
                                   gravity=case.data["gravity"]))
    summary = run_case(case, out, device=device, writers=writers,
                       progress=None if not args.no_progress else False, checkpoint_every=every)
    return _report(summary, case.name, out)


def _has_matplotlib() -> bool:
    import importlib.util

    return importlib.util.find_spec("matplotlib") is not None


def _refuse_unfinished(out: Path, overwrite: bool) -> None:
    """CaseError when ``out`` holds the checkpoint of a run that did not complete (unless ``overwrite``)."""
    from .run_files import read_summary

    if overwrite or not (out / "checkpoint.npz").is_file():
        return
    prev = read_summary(out)
    if prev.get("status") == "completed":
        return
    raise CaseError(f"{out}: holds the checkpoint of a run that did not complete ({prev.get('status', 'no summary')}"
                    f", t = {prev.get('simulated_time_s', '?')} s); allowed: warp-isph resume {out} to continue it, "
                    "--overwrite to start again there, or another --out")


def _cmd_resume(args) -> int:
    from .runner import _check_every, resume_run

    out = Path(args.dir)
    if not out.is_dir():
        raise CaseError(f"resume {out}: no such folder; allowed: the output folder of an interrupted run")
    every = _check_every(args.checkpoint_every)
    device = _device(args.device) if args.device is not None else None
    writers = [_usd_writer(Path(args.usd))] if args.usd else []
    summary = resume_run(out, device=device, writers=writers,
                         progress=None if not args.no_progress else False, checkpoint_every=every)
    return _report(summary, summary["case"], out)


def _cmd_usd_check(args) -> int:
    try:
        from warp_isph.adapters.usd import check_stage
    except ImportError as exc:
        raise CaseError(f"usd-check: {exc}; allowed: install usd-core (pip install warp-isph[usd])") from None
    if not Path(args.path).exists():
        raise CaseError(f"usd-check: {args.path}: no such file; allowed: a .usd, .usda or .usdc stage")
    res = check_stage(args.path)
    for k, v in res.items():
        if k != "errors":
            print(f"{k}: {v}")
    for e in res.get("errors", []):
        print(f"error: {e}", file=sys.stderr)
    return EXIT_FAILED if res.get("errors") else EXIT_OK


def _cmd_fmu(args) -> int:
    if (args.case is None) == (args.rom is None):
        raise CaseError("fmu: give a CASE or --rom ROM_JSON (one of them)")
    try:
        from warp_isph.adapters.fmi import build_fmu
        from warp_isph.adapters.rom_fmu import build_rom_fmu
    except ImportError as exc:
        raise CaseError(f"fmu: {exc}; allowed: install the FMI extras (pip install warp-isph[fmi])") from None
    if args.rom is not None:
        if args.overrides:
            raise CaseError("fmu --rom: --set applies to a case, not to a ROM")
        path = build_rom_fmu(args.rom, args.output)
        print(f"wrote {path}")
        return EXIT_OK
    from warp_isph.adapters.ship_fmu import build_ship_fmu, is_ship_file

    if is_ship_file(args.case):
        if args.overrides:
            raise CaseError("fmu SHIP.toml: --set applies to a case; a ship file's tanks carry their own set = {...}")
        path = build_ship_fmu(args.case, args.output)
        print(f"wrote {path}")
        return EXIT_OK
    path = build_fmu(args.case, args.output, args.overrides)
    print(f"wrote {path}")
    return EXIT_OK


def _cmd_rom(args) -> int:
    from .rom_identify import identify

    data = identify(args.case, Path(args.out), modes=args.modes, dof=args.dof, overrides=args.overrides,
                    workers=args.workers, scheduler=args.scheduler, device=args.device,
                    progress=False if args.no_progress else None)
    m1, t1 = data["modes"][0], data["theory"]["modes"][0]
    print(f"rom: {data['dof']}, mode 1 omega {m1['omega']:.4f} rad/s (theory {t1['omega']:.4f}), mass "
          f"{m1['mass']:.4g} (theory {t1['mass']:.4g}), damping ratio {m1['damping_ratio']:.3g} +- "
          f"{data['identification']['decay']['damping_ratio_uncertainty']:.2g}, height {m1['height']:.4f} m "
          f"(theory {t1['height']:.4f}); {Path(args.out) / 'rom.json'}")
    return EXIT_OK


def _cmd_sweep(args) -> int:
    from .sweep import parse_vary, run_sweep

    if args.workers is not None and args.workers < 1:
        raise CaseError(f"--workers {args.workers}: allowed: an integer >= 1")
    if args.steady_periods < 1:
        raise CaseError(f"--steady-periods {args.steady_periods}: allowed: an integer >= 1")
    vary = [parse_vary(v) for v in args.vary]
    out = Path(args.out)
    rows = run_sweep(args.case, vary, out, overrides=args.overrides, zipped=args.zip, workers=args.workers,
                     scheduler=args.scheduler, device=args.device, steady_periods=args.steady_periods,
                     progress=False if args.no_progress else None)
    ok = sum(1 for r in rows if r["status"] == "completed")
    print(f"sweep: {ok} of {len(rows)} points completed; table {out / 'sweep.csv'}")
    for r in rows:
        if r["status"] != "completed":
            print(f"  {r['status']}: {', '.join(f'{k}={r[k]}' for k, _ in vary)}: {r['reason']}")
    return EXIT_OK if ok == len(rows) else EXIT_FAILED


class _StderrHandler(logging.Handler):
    """Writes to whatever sys.stderr is when a record comes (so repeated in-process calls work)."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            sys.stderr.write(self.format(record) + "\n")
        except Exception:  # noqa: BLE001 - logging must never raise
            self.handleError(record)


def _setup_logging(debug: bool) -> None:
    logger = logging.getLogger("warp_isph")
    if not any(isinstance(h, _StderrHandler) for h in logger.handlers):
        h = _StderrHandler()
        h.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
        logger.addHandler(h)
        logger.propagate = False
    logger.setLevel(logging.DEBUG if debug else logging.WARNING)


def _interrupt(signum, _frame):
    raise KeyboardInterrupt(signal.Signals(signum).name)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``warp-isph`` command line with ``argv`` (None: ``sys.argv[1:]``).

    Returns the exit code (module docstring; argparse's own code for usage errors
    and ``--help``); errors are printed on stderr, not raised, except with ``--debug``.
    SIGTERM before a run installs its own handlers (start-up: imports, kernel builds)
    ends the command like Ctrl-C: "interrupted", exit 130.
    """
    try:
        previous = signal.signal(signal.SIGTERM, _interrupt)
    except ValueError:                  # not the main thread: leave the signals alone
        previous = None
    try:
        return _main(argv)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _main(argv: Sequence[str] | None) -> int:
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exc:           # argparse: usage error (2) or --help (0)
        return int(exc.code) if isinstance(exc.code, int) else EXIT_BAD_INPUT
    debug = getattr(args, "debug", False)
    import warp as wp

    wp.config.log_level = wp.LOG_INFO if debug else wp.LOG_WARNING
    _setup_logging(debug)
    commands = {"run": _cmd_run, "resume": _cmd_resume, "cases": _cmd_cases, "usd-check": _cmd_usd_check,
                "fmu": _cmd_fmu, "sweep": _cmd_sweep, "rom": _cmd_rom}
    try:
        return commands[args.command](args)
    except CaseError as exc:
        if debug:
            raise
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (SimulationError, WarpISPHError) as exc:
        if debug:
            raise
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        if debug:
            raise
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # noqa: BLE001 - a bug: one line, the traceback with --debug
        if debug:
            raise
        print(f"error: internal error: {type(exc).__name__}: {exc} (run with --debug for the traceback)",
              file=sys.stderr)
        return EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())
