"""Who may talk to the teaching server: the checks of every request, before it is handled.

The teaching page answers the robot's questions and writes a person's answers, so no other
web page may do either. A browser lets any page *send* a request to ``127.0.0.1`` (a form, or a
``fetch`` with ``Content-Type: text/plain`` needs no preflight), and a page on a domain that
resolves to ``127.0.0.1`` (DNS rebinding) may even read the replies. The server therefore
accepts:

- any request only with a ``Host`` header naming the address it serves
  (``127.0.0.1:PORT``, ``localhost:PORT``, ``[::1]:PORT`` or the ``--host`` given), which
  defeats DNS rebinding;
- a state-changing request (``POST``) only with an ``Origin`` (or, without one, a ``Referer``)
  of that same address, ``Content-Type: application/json``, and the per-server token of
  :data:`TOKEN_HEADER`, which the page reads from its own HTML (another origin cannot read it);
- a body of at most :data:`MAX_BODY` bytes (refused from its ``Content-Length``, before it is
  read), holding JSON nested at most :data:`MAX_DEPTH` deep.

Each check raises :class:`RequestRefusedError` with the HTTP status and a one-line reason.
"""

from __future__ import annotations

import hmac
import json
from collections.abc import Iterable, Mapping
from http import HTTPStatus
from typing import Any
from urllib.parse import urlsplit

from torchsym.errors import TorchsymError

__all__ = [
    "MAX_BODY",
    "MAX_DEPTH",
    "TOKEN_HEADER",
    "RequestRefusedError",
    "check_host",
    "check_post",
    "json_depth",
    "parse_body",
    "served_hosts",
]

TOKEN_HEADER = "X-Torchsym-Token"
"""The header carrying the page's token on every ``POST``."""

MAX_BODY = 10_000
"""Largest request body in bytes (an answer is under 100)."""

MAX_DEPTH = 4
"""Deepest JSON nesting of a request body (an answer is one flat object: depth 1)."""


class RequestRefusedError(TorchsymError, PermissionError):
    """A request the teaching server does not handle.

    Attributes:
        status: The HTTP status of the refusal (403, 400, 411, 413 or 415).
        reason: One line saying what was wrong.
    """

    def __init__(self, status: HTTPStatus, reason: str) -> None:
        super().__init__(reason)
        self.status = status
        self.reason = reason


def served_hosts(host: str, port: int) -> frozenset[str]:
    """The ``Host`` header values that name the server.

    Args:
        host: The address it is bound to (``--host``).
        port: The port it is bound to.

    Returns:
        ``127.0.0.1:PORT``, ``localhost:PORT``, ``[::1]:PORT`` and ``HOST:PORT`` (IPv6
        addresses in brackets), lower case.
    """
    shown = f"[{host}]" if ":" in host and not host.startswith("[") else host
    names = ("127.0.0.1", "localhost", "[::1]", shown)
    return frozenset(f"{n.lower()}:{port}" for n in names)


def check_host(headers: Mapping[str, str], hosts: Iterable[str]) -> None:
    """Refuse a request whose ``Host`` header does not name the server.

    Args:
        headers: The request headers.
        hosts: :func:`served_hosts`.

    Raises:
        RequestRefusedError: 403 for a missing or foreign ``Host``.
    """
    got = headers.get("Host")
    if got is None:
        raise RequestRefusedError(HTTPStatus.FORBIDDEN, "no Host header")
    if got.strip().lower() not in hosts:
        raise RequestRefusedError(
            HTTPStatus.FORBIDDEN, f"Host {got!r} is not this server ({', '.join(sorted(hosts))})"
        )


def check_post(headers: Mapping[str, str], hosts: Iterable[str], token: str) -> int:
    """Refuse a state-changing request from anywhere but the page itself.

    Args:
        headers: The request headers (``Host`` already checked by :func:`check_host`).
        hosts: :func:`served_hosts`.
        token: The server's token (:data:`TOKEN_HEADER`).

    Returns:
        The body's length from ``Content-Length``, at most :data:`MAX_BODY`.

    Raises:
        RequestRefusedError: 403 for a foreign or missing origin or a wrong token, 415 for
            another content type, 411 / 400 / 413 for a missing, bad or too large length.
    """
    origin = headers.get("Origin")
    source = origin if origin is not None else headers.get("Referer")
    if source is None:
        raise RequestRefusedError(HTTPStatus.FORBIDDEN, "no Origin or Referer header")
    parts = urlsplit(source)
    if parts.scheme != "http" or parts.netloc.lower() not in hosts:
        what = "Origin" if origin is not None else "Referer"
        raise RequestRefusedError(HTTPStatus.FORBIDDEN, f"{what} {source!r} is not this page")
    ctype = headers.get("Content-Type", "").split(";", 1)[0].strip().lower()
    if ctype != "application/json":
        raise RequestRefusedError(
            HTTPStatus.UNSUPPORTED_MEDIA_TYPE,
            f"Content-Type must be application/json, got {ctype or 'none'!r}",
        )
    if not hmac.compare_digest(headers.get(TOKEN_HEADER, "").encode(), token.encode()):
        raise RequestRefusedError(HTTPStatus.FORBIDDEN, f"missing or wrong {TOKEN_HEADER}")
    length = headers.get("Content-Length")
    if length is None:
        raise RequestRefusedError(HTTPStatus.LENGTH_REQUIRED, "no Content-Length header")
    try:
        n = int(length)
    except ValueError:
        raise RequestRefusedError(
            HTTPStatus.BAD_REQUEST, f"bad Content-Length {length!r}"
        ) from None
    if n < 0:
        raise RequestRefusedError(HTTPStatus.BAD_REQUEST, f"bad Content-Length {length!r}")
    if n > MAX_BODY:
        raise RequestRefusedError(
            HTTPStatus.REQUEST_ENTITY_TOO_LARGE, f"body of {n} bytes; at most {MAX_BODY}"
        )
    return n


def json_depth(raw: bytes) -> int:
    """How deep the arrays and objects of a JSON text nest, without parsing it.

    Brackets inside strings do not count. A malformed text gets the depth of its brackets;
    the parser rejects it afterwards.

    Args:
        raw: The text, UTF-8.

    Returns:
        The deepest nesting: ``0`` for a scalar, ``1`` for a flat object.
    """
    depth = deepest = 0
    in_string = escaped = False
    for byte in raw:
        if in_string:
            if escaped:
                escaped = False
            elif byte == 0x5C:  # backslash
                escaped = True
            elif byte == 0x22:  # quote
                in_string = False
        elif byte == 0x22:
            in_string = True
        elif byte in (0x5B, 0x7B):  # [ {
            depth += 1
            deepest = max(deepest, depth)
        elif byte in (0x5D, 0x7D):  # ] }
            depth -= 1
    return deepest


def parse_body(raw: bytes) -> Any:
    """The JSON of a request body, nested at most :data:`MAX_DEPTH` deep.

    Args:
        raw: The body.

    Returns:
        The parsed value (``{}`` for an empty body).

    Raises:
        RequestRefusedError: 400 for nesting deeper than :data:`MAX_DEPTH` or for text that
            is not JSON.
    """
    if json_depth(raw) > MAX_DEPTH:
        raise RequestRefusedError(
            HTTPStatus.BAD_REQUEST, f"JSON nested deeper than {MAX_DEPTH} levels"
        )
    try:
        return json.loads(raw or b"{}")
    except (ValueError, RecursionError) as e:
        raise RequestRefusedError(HTTPStatus.BAD_REQUEST, f"body is not JSON: {e}") from None
