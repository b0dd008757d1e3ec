"""Network addresses given on the command line: parsed, resolved and bound before any work,
and a failure blamed on the option that caused it (version 1 of the protocol is IPv4)."""

from __future__ import annotations

import errno
import socket
from urllib.parse import urlparse

from shaketable.errors import ConfigError


def resolve_rig_url(url: str) -> tuple[str, int]:
    """``udp://HOST:PORT`` -> (IPv4 address, port), or a ConfigError naming what is wrong."""
    example = "e.g. --rig udp://127.0.0.1:5005"
    u = urlparse(url)
    if u.scheme != "udp" or not u.netloc:
        raise ConfigError(f"--rig {url!r}: expected udp://HOST:PORT, {example}")
    try:
        port = u.port
    except ValueError:
        port = -1
    if port is None or not 1 <= port <= 65535:
        raise ConfigError(f"--rig {url!r}: expected a port in 1..65535 after the host, "
                          f"{example}")
    host = u.hostname or ""
    if ":" in host:
        raise ConfigError(f"--rig {url!r}: an IPv6 address; version 1 of the rig protocol "
                          f"runs over IPv4: give the rig's IPv4 address, {example}")
    try:
        infos = socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_DGRAM)
    except (socket.gaierror, UnicodeError) as exc:
        why = exc.strerror if isinstance(exc, socket.gaierror) else str(exc)
        raise ConfigError(f"--rig {url!r}: the host {host!r} cannot be resolved ({why}); "
                          f"give the rig's IPv4 address or a name this host resolves, "
                          f"{example}") from None
    return infos[0][4][0], port


def bind_error(host: str, port: int, exc: OSError, default_port: int = 5005) -> ConfigError:
    """The option to blame when a socket cannot be bound to ``host:port``."""
    if isinstance(exc, socket.gaierror) or exc.errno in (errno.EADDRNOTAVAIL, errno.EINVAL):
        return ConfigError(f"--host {host}: not an address of this host ({exc.strerror or exc}); "
                           "give one of its IPv4 addresses, e.g. --host 127.0.0.1")
    why = "is in use" if exc.errno == errno.EADDRINUSE else f"cannot be used ({exc.strerror})"
    return ConfigError(f"--port {port}: {host}:{port} {why}; give a free port (e.g. --port "
                       f"{port + 1 if port else default_port}) or --port 0 for any free one")
