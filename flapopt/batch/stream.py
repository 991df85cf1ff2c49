"""Per-case results from Dask workers, straight to the coordinator, beside Dask.

A Dask task runs a chunk of cases (:class:`~flapopt.batch.backends.DaskBackend`), and its return
value reaches the coordinator only when the whole chunk is done. So that a batch killed in the
middle of a chunk loses no case that has finished, every worker also sends each outcome the moment
it exists over a socket to the coordinator, which stores it at once:

* :class:`ResultChannel` (coordinator) listens on an ephemeral port of the interface that reaches
  the scheduler and authenticates each connection with a per-batch key (``multiprocessing.connection``:
  HMAC challenge, then pickled messages; only holders of the key, sent with the tasks, can connect);
* :func:`send` (worker) keeps one connection per worker thread and sends ``(chunk, key, outcome)``.

The chunk's return value still carries every outcome, and the coordinator takes from it the ones
the channel did not deliver. Where a worker cannot reach the coordinator (a remote cluster behind a
firewall) nothing breaks: :func:`send` gives up after one failed connection per channel and the
outcomes arrive per chunk, as without the channel.
"""

from __future__ import annotations

import queue
import secrets
import socket
import threading
from multiprocessing.connection import Client, Listener

__all__ = ["ResultChannel", "send", "local_address_towards"]

_CONNECT_TIMEOUT_S = 2.0


def local_address_towards(address: str) -> str:
    """The IP of this machine's interface that routes to ``address`` (``tcp://host:port`` or ``host:port``).

    Returns ``127.0.0.1`` for local addresses or when it cannot be determined.
    """
    hostport = address.split("://", 1)[-1]
    host, _, port = hostport.rpartition(":")
    host = host.strip("[]")
    if host in ("", "localhost", "127.0.0.1", "::1"):
        return "127.0.0.1"
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:  # no packet is sent: routing only
            s.connect((host, int(port or 8786)))
            return s.getsockname()[0]
    except (OSError, ValueError):
        return "127.0.0.1"


class ResultChannel:
    """Coordinator end: accept authenticated connections and collect their messages in :attr:`inbox`.

    Parameters
    ----------
    host : str
        Interface to listen on (an ephemeral port is chosen).
    """

    def __init__(self, host: str = "127.0.0.1") -> None:
        self._authkey = secrets.token_bytes(16)
        self._listener = Listener((host, 0), authkey=self._authkey)
        self.address = self._listener.address
        self.inbox: queue.Queue = queue.Queue()
        self._closed = False
        self._conns: list = []
        threading.Thread(target=self._accept, name="flapopt-result-channel", daemon=True).start()

    @property
    def ticket(self) -> tuple:
        """``(address, authkey)``: what a worker needs to connect (sent with each task)."""
        return (tuple(self.address), self._authkey)

    def _accept(self) -> None:
        while not self._closed:
            try:
                conn = self._listener.accept()
            except Exception:  # noqa: BLE001 - closed listener, failed handshake, reset: keep serving or stop
                if self._closed:
                    return
                continue
            self._conns.append(conn)
            threading.Thread(target=self._read, args=(conn,), daemon=True).start()

    def _read(self, conn) -> None:
        try:
            while True:
                self.inbox.put(conn.recv())
        except Exception:  # noqa: BLE001 - EOF, reset, unpicklable: the chunk's return value still has them
            pass
        finally:
            conn.close()

    def close(self) -> None:
        """Stop listening and drop the connections."""
        self._closed = True
        try:
            self._listener.close()
        except OSError:  # pragma: no cover
            pass
        for conn in self._conns:
            try:
                conn.close()
            except OSError:  # pragma: no cover
                pass


_local = threading.local()


def send(ticket: tuple, message) -> bool:
    """Send ``message`` on this thread's connection for ``ticket`` (connecting first); False if it cannot.

    A channel that cannot be reached is not tried again by this thread (the outcomes then arrive
    with the chunk's return value).
    """
    if getattr(_local, "failed", None) == ticket:
        return False
    conn = getattr(_local, "conn", None) if getattr(_local, "ticket", None) == ticket else None
    if conn is None:
        address, authkey = ticket
        try:  # a bounded probe first: an unreachable host would block connect() for minutes
            socket.create_connection(tuple(address), timeout=_CONNECT_TIMEOUT_S).close()
            conn = Client(tuple(address), authkey=authkey)
        except Exception:  # noqa: BLE001 - refused, timed out, auth failed: fall back to the chunk result
            _local.failed = ticket
            return False
        old = getattr(_local, "conn", None)
        if old is not None:
            try:
                old.close()
            except OSError:  # pragma: no cover
                pass
        _local.conn, _local.ticket = conn, ticket
    try:
        conn.send(message)
        return True
    except Exception:  # noqa: BLE001 - the coordinator went away: the chunk result is the fallback
        _local.conn = None
        _local.failed = ticket
        return False
