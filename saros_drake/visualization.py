"""Meshcat, bound to this machine unless the user says otherwise, and quiet.

Drake's own default host is every interface; a simulator that streams a
spacecraft's state has no business serving it to the whole network by
default.

Drake logs "Meshcat listening for connections at <url>" for every server it
starts. Most of ours are not for anyone to open: ``saros run`` writes
replay.html through a Meshcat of its own (``Meshcat.StaticHtml``), and a
study's workers write one per run they keep. So :func:`start_meshcat` drops
that one line, and a caller whose user should open the viewer shows the URL
where that user looks: ``saros run --meshcat`` prints it, the notebooks
print it and display it as a link (:func:`meshcat_link`).
"""

import contextlib
import html
import logging
import threading

from pydrake.geometry import Meshcat, MeshcatParams

#: The start of the line Drake logs for every new Meshcat server.
LISTENING_MESSAGE = "Meshcat listening for connections"

#: pydrake sends Drake's C++ log to this Python logger.
_DRAKE_LOGGER = logging.getLogger("drake")


class _DropListening(logging.Filter):
    """Drops Drake's "Meshcat listening" records and nothing else."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not record.getMessage().startswith(LISTENING_MESSAGE)


_DROP_LISTENING = _DropListening()
# Threads may start Meshcats at once: the filter is on the shared logger
# while any of them is starting one.
_quiet_lock = threading.Lock()
_quiet_starts = 0


@contextlib.contextmanager
def _without_listening_line():
    global _quiet_starts
    with _quiet_lock:
        if _quiet_starts == 0:
            _DRAKE_LOGGER.addFilter(_DROP_LISTENING)
        _quiet_starts += 1
    try:
        yield
    finally:
        with _quiet_lock:
            _quiet_starts -= 1
            if _quiet_starts == 0:
                _DRAKE_LOGGER.removeFilter(_DROP_LISTENING)


def start_meshcat(host: str = "localhost", port: int | None = None) -> Meshcat:
    """A new Meshcat server on ``host`` (default localhost) and ``port``
    (default: the first free one from 7000), started without Drake's
    "Meshcat listening" line: show ``web_url()`` to whoever should open it.

    Every call starts a server of its own (a port and a thread, until the
    Meshcat is deleted): pass the one you have to whatever draws next.
    """
    params = MeshcatParams(host=host)
    if port is not None:
        params.port = port
    with _without_listening_line():
        return Meshcat(params)


class MeshcatLink:
    """A Meshcat's URL that a notebook displays as a link (``_repr_html_``)
    and a plain-text front end as the URL itself."""

    def __init__(self, url: str):
        self.url = url

    def __repr__(self) -> str:
        return f"Meshcat: {self.url}"

    def _repr_html_(self) -> str:
        url = html.escape(self.url, quote=True)
        return f'Meshcat: <a href="{url}" target="_blank">{url}</a>'


def meshcat_link(meshcat: Meshcat) -> MeshcatLink:
    """The viewer's URL as a link: a notebook cell ending in
    ``meshcat_link(meshcat)`` shows it."""
    return MeshcatLink(meshcat.web_url())
