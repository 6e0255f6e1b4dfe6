"""The bridge: the command line, wire protocols and the servers that answer pose queries.

`bridge.Client` asks a running ``simtwo-bridge serve`` for estimates over UDP or ZeroMQ.
"""


def __getattr__(name: str):
    # The command line imports this package; the client's imports (ZeroMQ, OpenCV) wait.
    if name == "Client":
        from bridge.client import Client

        return Client
    if name == "Reply":
        from bridge.protocol import Reply

        return Reply
    raise AttributeError(f"module 'bridge' has no attribute {name!r}")


__all__ = ["Client", "Reply"]
