"""The ``serve`` command: one estimator answering pose queries over UDP and ZeroMQ."""

from __future__ import annotations

import argparse
import logging
import signal
import sys
from pathlib import Path

from bridge.endpoints import DEFAULT_HOST, DEFAULT_UDP_PORT, DEFAULT_ZMQ_PORT, Endpoints
from estimator.device import DEVICE_HELP, device_spec
from estimator.options import RUNTIMES
from scenes.camera import RENDERERS
from scenes.cliargs import examples, positive_float, positive_int


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register ``serve`` on the main parser's subcommands."""
    s = sub.add_parser(
        "serve",
        help="answer pose queries from SimTwo scripts, the Python sim and robots",
        description="Load a model and a PyBullet mirror of the scene and answer pose queries: "
        "over UDP in SimTwo's text convention (with the robot's true pose the bridge renders "
        "its camera; without, it uses SimTwo's camera stream), and over ZeroMQ with an image "
        "or a pose. See docs/protocol.md.",
        epilog=examples(
            "serve",
            "serve --simtwo-camera tcp://127.0.0.1:9899",
            "serve --model analytic --zmq --udp off",
            "serve --runtime torch --device cuda",
        ),
    )
    s.add_argument("--model", type=Path, default=None,
                   help="model directory (simtwo-bridge train; default: the model shipped "
                   "with the bundled scene), a baseline directory (simtwo-bridge compare) or "
                   "analytic (the scene's markers)")  # fmt: skip
    s.add_argument("--fuse-markers", action="store_true",
                   help="average the CNN's pose with the scene's markers' (the analytic "
                   "method), weighted by their precisions, where they agree within 5 cm and 5° "
                   "(docs/estimator.md)")  # fmt: skip
    s.add_argument("--scene", type=Path, default=None,
                   help="scene folder or scene.xml to render poses in (default: the bundled "
                   "scene)")  # fmt: skip
    s.add_argument("--host", default=DEFAULT_HOST,
                   help=f"address of the endpoints given without one (default {DEFAULT_HOST}; "
                   "0.0.0.0 listens on every interface)")  # fmt: skip
    s.add_argument("--udp", type=_udp_arg, default=None, metavar="[HOST:]PORT",
                   help=f"UDP endpoint, SimTwo's text convention (default HOST:{DEFAULT_UDP_PORT}; "
                   "'off' for none)")  # fmt: skip
    s.add_argument("--reply-port", type=_port, default=None,
                   help="send UDP replies to this port of the sender's host (default: the "
                   "port the request came from, 9808 for SimTwo)")  # fmt: skip
    s.add_argument(
        "--zmq",
        nargs="?",
        const="",
        default=None,
        metavar="ENDPOINT",
        help=f"also serve ZeroMQ request/reply (default tcp://HOST:{DEFAULT_ZMQ_PORT})",
    )
    s.add_argument(
        "--simtwo-camera",
        default=None,
        metavar="ENDPOINT",
        help="subscribe to SimTwo's camera stream, e.g. tcp://127.0.0.1:9899",
    )
    s.add_argument("--backlog", type=positive_int, default=16,
                   help="requests held while the estimator is busy; the newest is answered "
                   "first (default 16)")  # fmt: skip
    s.add_argument(
        "--max-wait-ms",
        type=positive_float,
        default=100.0,
        help="reject requests that waited longer than this, ms",
    )
    s.add_argument("--runtime", choices=RUNTIMES, default="onnx",
                   help="what runs the network: onnx (onnxruntime, the default: several "
                   "times faster on a CPU; the graph is cached as MODEL/model.onnx) or "
                   "torch")  # fmt: skip
    s.add_argument("--device", type=device_spec, default="auto",
                   help=DEVICE_HELP + "; onnxruntime runs on CUDA with the onnxruntime-gpu "
                   "package, which auto takes where it is installed")  # fmt: skip
    s.add_argument("--threads", type=positive_int, default=None,
                   help="threads of the network (default: as many as the runtime picks, one "
                   "per core)")  # fmt: skip
    s.add_argument("--renderer", choices=RENDERERS, default="tiny",
                   help="PyBullet's renderer of pose queries: tiny (TinyRenderer, on the CPU) "
                   "or egl (OpenGL through EGL, on a GPU where there is one)")  # fmt: skip
    s.set_defaults(func=_serve)


def endpoints_from_args(args: argparse.Namespace) -> Endpoints:
    """The endpoints the command line asks for."""
    udp = None
    if args.udp != "off":
        host, port = args.udp or ("", DEFAULT_UDP_PORT)
        udp = (host or args.host, port)
    zmq_endpoint = None
    if args.zmq is not None:
        zmq_endpoint = args.zmq or f"tcp://{args.host}:{DEFAULT_ZMQ_PORT}"
    return Endpoints(
        udp=udp, reply_port=args.reply_port, zmq=zmq_endpoint, simtwo_camera=args.simtwo_camera
    )


def _serve(args: argparse.Namespace) -> int:
    import torch

    from bridge.handler import PoseService
    from bridge.server import Server

    logging.getLogger("bridge").setLevel(logging.INFO)
    if args.threads is not None:
        torch.set_num_threads(max(1, args.threads))
    from estimator.model.inference import BUNDLED_MODEL

    endpoints = endpoints_from_args(args)
    args.model = args.model or BUNDLED_MODEL
    service = PoseService.open(args.model, args.scene, renderer=args.renderer,
                               runtime=args.runtime, threads=args.threads,
                               fuse_markers=args.fuse_markers, device=args.device)  # fmt: skip
    try:
        server = Server(service, endpoints, backlog=args.backlog, max_wait_ms=args.max_wait_ms)
    except Exception:
        service.close()
        raise
    w, h = service.estimator.input_size
    print(f"simtwo-bridge serve: model {args.model} ({w}×{h}, {_runs_on(service.estimator)}), "
          f"scene {service.scene.folder}")  # fmt: skip
    for line in server.listening:
        print(f"listening: {line}")
    print("ready", flush=True)
    # Ctrl-C, a service manager's stop, and Ctrl-Break in a Windows console.
    for name in ("SIGINT", "SIGTERM", "SIGBREAK"):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), lambda *_: server.stop())
    try:
        server.serve()
    finally:
        server.close()
        service.close()
    c = server.counts
    print(f"stopped: {c.answered} answered, {c.errors} errors, {c.rejected} rejected as stale "
          f"or busy, {c.dropped} dropped", file=sys.stderr)  # fmt: skip
    return 0


def _runs_on(estimator) -> str:
    """Where `estimator`'s network runs (`PoseEstimator.runs_on`, that of a fused one's CNN);
    a marker baseline runs on the CPU."""
    cnn = getattr(estimator, "cnn", estimator)
    return getattr(cnn, "runs_on", "marker baseline, on the CPU")


def _udp_arg(text: str) -> tuple[str, int] | str:
    if text == "off":
        return text
    host, _, port = text.rpartition(":")
    return host, _port(port)


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"port {port} is outside 0…65535")
    return port
