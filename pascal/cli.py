"""The ``pascal`` commands: run a SimTwo script headless against the Python sim and the
bridge, compile one, check one against SimTwo's function list, print a shipped one."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register ``pascal run|compile|check|script`` on the main parser's subcommands."""
    p = sub.add_parser("pascal", help="run SimTwo Pascal scripts headless (Free Pascal host)",
                       description="SimTwo control.pas scripts, compiled unchanged with Free "
                       "Pascal against a host that provides SimTwo's script functions, run in "
                       "lock-step with the Python sim.")  # fmt: skip
    verbs = p.add_subparsers(dest="verb", required=True, metavar="VERB")

    r = verbs.add_parser("run", help="run a script on the sim, localized by a bridge it starts",
                         description="Compile SCRIPT (cached by content), start the bridge "
                         "(simtwo-bridge serve) on a free UDP port, and run the script every "
                         "script period in lock-step with the Python sim. The script reads the "
                         "bridge's port as the scene constant BridgePort. Writes trajectory.csv, "
                         "paths.png, summary.md and script.log to --out.")  # fmt: skip
    r.add_argument("script", help="a .pas file, or a shipped script: route, query")
    r.add_argument("--scene", type=Path, default=None,
                   help="scene folder or scene.xml (default: the bundled scene)")  # fmt: skip
    r.add_argument(
        "--model",
        type=Path,
        default=None,
        help="model directory for the bridge (default: the bundled scene's)",
    )
    r.add_argument("--route", type=Path, default=None,
                   help="route file (TOML) whose waypoints the run checks, by the true pose; "
                   "with it the run ends when all are reached (default for the shipped route "
                   "script: the scene's routes/tour.toml)")  # fmt: skip
    r.add_argument("--seconds", type=float, default=120.0, help="simulated time at most (s)")
    r.add_argument("--script-port", type=int, default=9808, metavar="PORT",
                   help="the script socket's UDP port, SimTwo's 9808 by default; 0: any free "
                   "one")  # fmt: skip
    r.add_argument("--udp-wait-ms", type=int, default=2000, metavar="MS",
                   help="before each Control call, wait at most this long for the replies to "
                   "the datagrams of the last three calls (default 2000; 0: do not wait, as "
                   "in real time)")  # fmt: skip
    r.add_argument("--const", action="append", default=[], metavar="NAME=VALUE",
                   help="a scene constant for GetSceneConstant, over the scene's "
                   "(repeatable)")  # fmt: skip
    r.add_argument("--camera-stream", action="store_true",
                   help="publish the sim's camera in SimTwo's format and have the bridge read "
                   "it (--simtwo-camera); the scripts then send no pose "
                   "(BridgeCameraStream = 1). Frames arrive asynchronously, as SimTwo's do, so "
                   "such runs need not repeat exactly")  # fmt: skip
    r.add_argument("--seed", type=int, default=0, help="seed of random01")
    r.add_argument("--out", type=Path, default=Path("out/pascal"), help="output folder")
    r.add_argument("--quiet", action="store_true", help="no progress bar, no script output")
    r.set_defaults(func=_run)

    c = verbs.add_parser("compile", help="compile a script, printing errors by script line",
                         description="Compile SCRIPT into a headless host; prints the "
                         "binary's path, or fpc's errors at the script's lines.")  # fmt: skip
    c.add_argument("script", help="a .pas file, or a shipped script: route, query")
    c.set_defaults(func=_compile)

    k = verbs.add_parser("check", help="list functions a script calls that SimTwo lacks",
                         description="Check that SCRIPT calls only functions in SimTwo's "
                         "function list (funclist.txt, in SimTwo's scene folders), so that it "
                         "runs in SimTwo too.")  # fmt: skip
    k.add_argument("script", help="a .pas file, or a shipped script: route, query")
    k.add_argument("--funclist", type=Path, required=True, help="SimTwo's funclist.txt")
    k.set_defaults(func=_check)

    s = verbs.add_parser("script", help="print a shipped script (to copy as control.pas)")
    s.add_argument("name", choices=["route", "query"])
    s.set_defaults(func=_script)


def _run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    import scenes
    from bridge.launch import start_server
    from estimator.model.inference import BUNDLED_MODEL
    from pascal.build import compile_script, script_path
    from pascal.lockstep import Host
    from pascal.run import run_script
    from scenes.camera import SIMTWO_FRAME
    from sim.camera_publisher import CameraPublisher
    from sim.report import summary_text, write_outputs
    from sim.route import load_route, scene_route
    from sim.simulator import Sim

    scene = scenes.load(args.scene if args.scene is not None else scenes.BUNDLED_SCENE)
    model = args.model
    if model is None:
        if scene.folder != scenes.BUNDLED_SCENE:
            raise ValueError(f"--model MODEL_DIR is needed for {scene.folder}")
        model = BUNDLED_MODEL
    route_file = args.route
    if route_file is None and args.script == "route":
        route_file = scene_route(scene)
    route = load_route(route_file) if route_file is not None else None
    overrides = dict(_constant(item) for item in args.const)
    constants = dict(scene.constants)
    script = script_path(args.script)
    binary = compile_script(script)
    args.out.mkdir(parents=True, exist_ok=True)
    bridge_args = ["--model", str(model), "--scene", str(scene.folder), "--udp", "127.0.0.1:0"]
    publisher, size, before = None, (64, 48), None  # co-simulation: the bridge renders
    if args.camera_stream:
        publisher = CameraPublisher("tcp://127.0.0.1:*")
        bridge_args += ["--simtwo-camera", publisher.endpoint]
        constants["BRIDGECAMERASTREAM"] = 1.0
        size = SIMTWO_FRAME

        def before(sim) -> None:
            publisher.publish(sim.camera())

    try:
        server = start_server(bridge_args, args.out / "bridge.log")
    except BaseException:
        if publisher is not None:
            publisher.close()
        raise
    constants["BRIDGEPORT"] = float(server.udp[1])  # the bridge started here, over the scene's
    constants.update(overrides)
    bar = tqdm(total=round(args.seconds, 1), unit="sim s", disable=args.quiet, file=sys.stderr)

    def echo(t: float, line: str) -> None:
        if not args.quiet:
            tqdm.write(f"[{t:7.2f} s] {line}", file=sys.stdout)

    try:
        with Sim(scene, image_size=size) as sim, Host(
            binary, scene, period=sim.period, dt=sim.physics.dt, constants=constants,
            udp=("127.0.0.1", args.script_port), udp_wait=args.udp_wait_ms / 1000,
            seed=args.seed,
        ) as host:  # fmt: skip
            run = run_script(sim, host, seconds=args.seconds, route=route,
                             bridge_port=int(constants["BRIDGEPORT"]),
                             progress=lambda t: bar.update(round(t, 1) - bar.n),
                             echo=echo, before=before)  # fmt: skip
    finally:
        bar.close()
        server.stop()
        if publisher is not None:
            publisher.close()
    rate = run.periods / run.wall_s if run.wall_s else 0.0
    facts = (f"Script: {script.name}; {run.periods} Control calls at {rate:.1f} per second; "
             f"queries to the bridge: {run.queries}, answered with an estimate: "
             f"{run.answered}; replies waited for in vain: {run.waited_in_vain}.")  # fmt: skip
    if run.error:
        facts += f" The script stopped: {run.error}"
    summary = write_outputs(run.trajectory, scene, args.out,
                            {"script": str(script), "facts": facts, "error": run.error,
                             "control_calls": run.periods, "calls_per_s": rate,
                             "queries": run.queries, "answered": run.answered})  # fmt: skip
    (args.out / "script.log").write_text("".join(f"{t:.3f}\t{line}\n" for t, line in run.log))
    print(summary_text(run.trajectory, summary))
    print(f"wrote {args.out}/trajectory.csv, paths.png, summary.md, script.log")
    if run.error:
        print(f"simtwo-bridge: error: {script}: the script stopped: {run.error}", file=sys.stderr)
        return 1
    return 0 if run.trajectory.complete else 1


def _constant(item: str) -> tuple[str, float]:
    """NAME=NUMBER of --const, the name upper-cased as SimTwo's parser keeps it."""
    name, _, value = item.partition("=")
    try:
        number = float(value)
    except ValueError:
        number = None
    if not name.strip() or number is None:
        raise ValueError(f"--const {item!r}: use NAME=NUMBER")
    return name.strip().upper(), number


def _compile(args: argparse.Namespace) -> int:
    from pascal.build import compile_script

    print(compile_script(args.script))
    return 0


def _check(args: argparse.Namespace) -> int:
    from pascal.build import script_path
    from pascal.funclist import read_funclist, unknown_calls

    script = script_path(args.script)
    unknown = unknown_calls(script.read_text(encoding="latin-1"), read_funclist(args.funclist))
    for name, line in unknown:
        print(f"{script}:{line}: {name} is not in {args.funclist}")
    if not unknown:
        print(f"{script}: every function it calls is in {args.funclist}")
    return 1 if unknown else 0


def _script(args: argparse.Namespace) -> int:
    from pascal.build import SHIPPED

    sys.stdout.write(SHIPPED[args.name].read_text(encoding="latin-1"))
    return 0
