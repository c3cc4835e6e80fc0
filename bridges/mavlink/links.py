"""MAVLink transports in the MAVSDK URL style: ``udpout://host:port``, ``udpin://host:port``, ``tcpin://host:port``.

- ``udpout``: the vehicle binds an ephemeral local port and *sends first* to ``host:port``, the
  way PX4 SITL sends to MAVSDK (14540) and QGroundControl (14550). A loopback remote: bound on
  127.0.0.1, and it also answers any other local program that writes to that port. A remote host:
  bound on the one local address that routes to it (never 0.0.0.0), and only datagrams from that
  host:port are read; anything else is dropped and counted in :attr:`UdpLink.rejected`.
- ``udpin``: the vehicle binds ``host:port`` and answers every peer at the address its datagrams
  came from (peers are forgotten after :data:`PEER_TIMEOUT_S` of silence).
- ``tcpin``: the vehicle listens on ``host:port``; every accepted connection is a peer.

Links only move bytes. The endpoint parses them (one parser per peer) and decides what to send.
Sockets are opened in :meth:`Link.open`, never in ``__init__``. ``send`` is thread-safe (the
heartbeat thread and the simulation thread both send).
"""

from __future__ import annotations

import contextlib
import ipaddress
import socket
import threading
import time
from dataclasses import dataclass

PEER_TIMEOUT_S = 10.0  # [s] of wall time after which a silent udpin/udpout peer is dropped
MAX_UDP_PEERS = 64  # peers sent the broadcasts at once (a flood from many ports must not grow it)
DEFAULT_URLS = ("udpout://127.0.0.1:14540", "udpout://127.0.0.1:14550")
SCHEMES = ("udpout", "udpin", "tcpin")
_RECV_SIZE = 65535
# [B] kernel receive buffer asked for (clamped by net.core.rmem_max): a burst of a flood waits there
# for the I/O thread instead of being dropped by the kernel along with the other peers' datagrams
RCVBUF_BYTES = 4 * 1024 * 1024
READ_BATCH = 64  # datagrams per read: the endpoint yields the GIL between batches (see endpoint.py)

Peer = tuple  # (host, port) for UDP; ("tcp", fileno) for a TCP connection


class LinkUrlError(ValueError):
    """A link URL that cannot be used; the message says why."""


@dataclass(frozen=True)
class LinkUrl:
    scheme: str
    host: str
    port: int

    def __str__(self) -> str:
        return f"{self.scheme}://{self.host}:{self.port}"

    def shifted(self, offset: int) -> LinkUrl:
        """The same URL with the port shifted by ``offset`` (``--instance N``)."""
        return LinkUrl(self.scheme, self.host, self.port + offset)


def parse_url(url: str) -> LinkUrl:
    """``scheme://host:port`` -> LinkUrl (``udp://:P`` means udpin, ``udp://host:P`` udpout)."""
    if "://" not in url:
        raise LinkUrlError(f"link {url!r}: expected scheme://host:port with scheme one of {SCHEMES}")
    scheme, rest = url.split("://", 1)
    host, sep, port_s = rest.rpartition(":")
    if not sep or not port_s.isdigit() or not 0 < int(port_s) < 65536:
        raise LinkUrlError(f"link {url!r}: the port must be 1..65535")
    port = int(port_s)
    if scheme == "udp":  # MAVSDK's deprecated form
        scheme = "udpin" if host in ("", "0.0.0.0") else "udpout"
    if scheme not in SCHEMES:
        raise LinkUrlError(f"link {url!r}: scheme {scheme!r} is not one of {SCHEMES}")
    if scheme == "udpout" and host in ("", "0.0.0.0"):
        raise LinkUrlError(f"link {url!r}: udpout needs the remote host to send to")
    return LinkUrl(scheme, host or "127.0.0.1", port)


def _is_loopback(host: str) -> bool:
    try:
        return ipaddress.ip_address(socket.gethostbyname(host)).is_loopback
    except (OSError, ValueError):
        return False


def _local_bind_host(remote: str, port: int) -> str:
    """The local address a udpout link binds: 127.0.0.1 for a loopback remote, else the address of
    the interface that routes to the remote (the kernel's choice for a connected UDP socket)."""
    if _is_loopback(remote):
        return "127.0.0.1"
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        try:
            probe.connect((socket.gethostbyname(remote), port))  # no packet is sent
            return probe.getsockname()[0]
        except OSError as exc:
            raise LinkUrlError(f"link udpout://{remote}:{port}: no route to the remote ({exc})") from exc


class Link:
    """One transport: its sockets, its peers, and a thread-safe ``send``."""

    def __init__(self, url: LinkUrl) -> None:
        self.url = url
        self._lock = threading.Lock()
        self.tx_errors = 0

    # interface used by the endpoint
    def open(self) -> None: ...
    def close(self) -> None: ...
    def sockets(self) -> list[socket.socket]:
        return []

    def read(self, sock: socket.socket) -> list[tuple[Peer, bytes]]:
        return []

    def send(self, data: bytes, peer: Peer | None = None) -> None: ...
    def peers(self) -> list[Peer]:
        return []

    @property
    def stream_oriented(self) -> bool:
        return False


class UdpLink(Link):
    """udpout (sends first to a fixed remote) and udpin (answers whoever writes)."""

    def __init__(self, url: LinkUrl) -> None:
        super().__init__(url)
        self.sock: socket.socket | None = None
        self._peers: dict[Peer, float] = {}
        self._fixed: Peer | None = None
        self._only_fixed = False  # a remote udpout reads its own peer only
        self.rejected = 0  # datagrams dropped from anyone but a remote udpout's peer
        self.local_address: tuple[str, int] | None = None

    def open(self) -> None:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        with contextlib.suppress(OSError):
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)
        if self.url.scheme == "udpout":
            s.bind((_local_bind_host(self.url.host, self.url.port), 0))
            self._fixed = (socket.gethostbyname(self.url.host), self.url.port)
            self._only_fixed = not _is_loopback(self.url.host)
        else:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            s.bind((self.url.host, self.url.port))
        s.setblocking(False)
        self.sock = s
        self.local_address = s.getsockname()

    def close(self) -> None:
        if self.sock is not None:
            self.sock.close()
            self.sock = None

    def sockets(self) -> list[socket.socket]:
        return [self.sock] if self.sock is not None else []

    def read(self, sock: socket.socket) -> list[tuple[Peer, bytes]]:
        """Up to :data:`READ_BATCH` datagrams (more may be waiting: ``len(result) == READ_BATCH``)."""
        out: list[tuple[Peer, bytes]] = []
        now = time.monotonic()
        while len(out) < READ_BATCH:
            try:
                data, addr = sock.recvfrom(_RECV_SIZE)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # e.g. ECONNREFUSED reported for an earlier datagram
                continue
            if self._only_fixed and addr != self._fixed:
                self.rejected += 1
                continue
            with self._lock:
                if addr in self._peers or len(self._peers) < MAX_UDP_PEERS:
                    self._peers[addr] = now
            out.append((addr, data))
        return out

    def peers(self) -> list[Peer]:
        now = time.monotonic()
        with self._lock:
            for p in [p for p, t in self._peers.items() if now - t > PEER_TIMEOUT_S]:
                del self._peers[p]
            peers = list(self._peers)
        if self._fixed is not None and self._fixed not in peers:
            peers.append(self._fixed)
        return peers

    def send(self, data: bytes, peer: Peer | None = None) -> None:
        sock = self.sock
        if sock is None:
            return
        for p in [peer] if peer is not None else self.peers():
            try:
                sock.sendto(data, p)
            except OSError:
                self.tx_errors += 1


class TcpInLink(Link):
    """tcpin: a listening socket; each accepted connection is a peer ("tcp", fileno)."""

    def __init__(self, url: LinkUrl) -> None:
        super().__init__(url)
        self.server: socket.socket | None = None
        self._conns: dict[Peer, socket.socket] = {}
        self.local_address: tuple[str, int] | None = None

    @property
    def stream_oriented(self) -> bool:
        return True

    def open(self) -> None:
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind((self.url.host, self.url.port))
        s.listen(4)
        s.setblocking(False)
        self.server = s
        self.local_address = s.getsockname()

    def close(self) -> None:
        with self._lock:
            for c in self._conns.values():
                c.close()
            self._conns.clear()
        if self.server is not None:
            self.server.close()
            self.server = None

    def sockets(self) -> list[socket.socket]:
        with self._lock:
            conns = list(self._conns.values())
        return ([self.server] if self.server is not None else []) + conns

    def _drop(self, peer: Peer) -> None:
        with self._lock:
            c = self._conns.pop(peer, None)
        if c is not None:
            c.close()

    def read(self, sock: socket.socket) -> list[tuple[Peer, bytes]]:
        if sock is self.server:
            try:
                conn, _addr = sock.accept()
            except OSError:
                return []
            conn.setblocking(False)
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            with self._lock:
                self._conns[("tcp", conn.fileno())] = conn
            return []
        peer = ("tcp", sock.fileno())
        try:
            data = sock.recv(_RECV_SIZE)
        except (BlockingIOError, InterruptedError):
            return []
        except OSError:
            data = b""
        if not data:
            self._drop(peer)
            return []
        return [(peer, data)]

    def peers(self) -> list[Peer]:
        with self._lock:
            return list(self._conns)

    def send(self, data: bytes, peer: Peer | None = None) -> None:
        with self._lock:
            targets = [
                (p, self._conns[p]) for p in ([peer] if peer is not None else self._conns) if p in self._conns
            ]
        for p, conn in targets:
            try:
                conn.sendall(data)
            except BlockingIOError:
                self.tx_errors += 1  # a slow reader: drop this frame rather than stall the simulation
            except OSError:
                self.tx_errors += 1
                with contextlib.suppress(Exception):
                    self._drop(p)


def make_link(url: str | LinkUrl) -> Link:
    """The link object of a URL (not opened yet)."""
    u = parse_url(url) if isinstance(url, str) else url
    return TcpInLink(u) if u.scheme == "tcpin" else UdpLink(u)
