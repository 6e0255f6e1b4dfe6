"""The bridge: the command line, wire protocols and the servers that answer pose queries."""

__all__: list[str] = []
