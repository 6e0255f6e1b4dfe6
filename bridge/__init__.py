"""The bridge: the pose server that answers pose queries over UDP (SimTwo's scripts) and
ZeroMQ, its wire protocols, the ``serve`` command and the Python client.

`bridge.Client` asks a running ``simtwo-bridge serve`` for estimates over UDP or ZeroMQ.
May import scenes and estimator; never sim or pascal.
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
