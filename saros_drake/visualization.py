"""Meshcat, bound to this machine unless the user says otherwise.

Drake's own default host is every interface; a simulator that streams a
spacecraft's state has no business serving it to the whole network by
default.
"""

from pydrake.geometry import Meshcat, MeshcatParams


def start_meshcat(host: str = "localhost", port: int | None = None) -> Meshcat:
    """A new Meshcat server on ``host`` (default localhost) and ``port``
    (default: the first free one from 7000)."""
    params = MeshcatParams(host=host)
    if port is not None:
        params.port = port
    return Meshcat(params)
