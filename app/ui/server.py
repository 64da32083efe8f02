"""The review server: one workspace, one viser server, one session per browser.

``ReviewApp`` owns what browsers share: the workspace store, the frames of each
open case (decoded and encoded ahead, ``app.ui.frames``), the tracker runs and the
watcher that tells every browser of changes made elsewhere (``app.ui.watcher``).
Everything a browser sees or does goes through its own ``ClientSession``.

Access (docs/security.md): a browser sees nothing of the workspace until it has signed
in with a reviewer's personal secret (``app.ui.sign_in``), on loopback too; on any other
host it first enters the server's access token (``access_token``, at least 16 characters).
The websocket is refused unless its Origin is one of this server's own addresses (or one
given with ``allowed_origins``), so a web page elsewhere cannot drive a reviewer's browser
against it, and failed sign-ins are delayed and rate-limited per address.
"""

from __future__ import annotations

import ipaddress
import secrets
import socket
import threading
from concurrent.futures import ThreadPoolExecutor
from urllib.parse import urlsplit

import viser

from annotations.errors import BadInputError
from annotations.roster import MIN_SECRET_LENGTH
from annotations.store import Workspace
from app.loopback import is_loopback
from app.ui.client_state import ClientSession
from app.ui.frames import FrameSource
from app.ui.sign_in import SignInGuard, SignInLinks
from app.ui.watcher import WorkspaceWatcher

MIN_TOKEN_LENGTH = MIN_SECRET_LENGTH
# Close code for a websocket refused by policy (RFC 6455).
POLICY_VIOLATION = 1008


def access_token(host: str, token: str | None) -> tuple[str | None, bool]:
    """The token browsers must enter (None: none needed) and whether it was generated here."""
    if token is not None:
        return checked_token(token), False
    if is_loopback(host):
        return None, False
    return secrets.token_urlsafe(24), True


def checked_token(token: str) -> str:
    token = token.strip()
    if len(token) < MIN_TOKEN_LENGTH:
        raise BadInputError(f"the access token must have at least {MIN_TOKEN_LENGTH} characters "
                            f"(this one has {len(token)}); leave --token out to get a generated one", "--token")
    return token


def _origin_parts(origin: str) -> tuple[str, str, int] | None:
    """(scheme, host, port) of an Origin header, or None when it is not one (``null``, garbage)."""
    try:
        parts = urlsplit(origin.strip())
        port = parts.port
    except ValueError:
        return None
    if parts.scheme not in ("http", "https") or not parts.hostname or parts.path not in ("", "/"):
        return None
    return parts.scheme, parts.hostname.lower(), port or (443 if parts.scheme == "https" else 80)


def origin_allowed(origin: str | None, host_header: str | None, own_hosts: set[str], port: int,
                   extra_origins: tuple[str, ...] = ()) -> bool:
    """Whether a websocket from a page of ``origin`` may connect to this server.

    Allowed: a page served from one of this server's own addresses (``own_hosts``, at its
    ``port``), a page served from the IP address the browser connected to (an address
    cannot be re-bound by DNS, unlike a name), and the origins given in ``extra_origins``
    (a reverse proxy's). A missing Origin (no browser sends none) is refused.
    """
    if not origin:
        return False
    found = _origin_parts(origin)
    if found is None:
        return False
    if any(_origin_parts(extra) == found for extra in extra_origins):
        return True
    _, host, origin_port = found
    if origin_port != port:
        return False
    if host.strip("[]") in own_hosts:
        return True
    if host_header:
        connected = _origin_parts(f"http://{host_header}")
        if connected is not None and connected[1] == host and connected[2] == origin_port:
            try:
                ipaddress.ip_address(host.strip("[]"))
                return True
            except ValueError:
                return False
    return False


def own_hosts(bound_host: str) -> set[str]:
    """The names and addresses a browser may use for a server bound to ``bound_host``."""
    hosts = {"127.0.0.1", "::1", "localhost", bound_host.strip("[]").lower()}
    if bound_host in ("0.0.0.0", "::", ""):
        for name in {socket.gethostname(), socket.getfqdn()}:
            hosts.add(name.lower())
            try:
                hosts.update(info[4][0] for info in socket.getaddrinfo(name, None))
            except OSError:
                pass
    return {host for host in hosts if host}


class ReviewApp:
    def __init__(self, workspace_path, *, host: str = "127.0.0.1", port: int = 8080, token: str | None = None,
                 verbose: bool = False, allowed_origins: tuple[str, ...] = ()):
        self.token = None if token is None else checked_token(token)
        for origin in allowed_origins:
            if _origin_parts(origin) is None:
                raise BadInputError(f"not an origin: {origin!r} (expected e.g. https://review.example.org)",
                                    "--allow-origin")
        self.allowed_origins = tuple(allowed_origins)
        self.workspace = Workspace.open(workspace_path)
        self.guard = SignInGuard()
        self.links = SignInLinks()
        self._refused: set[int] = set()  # websockets closed for their Origin: never given a session
        self.running = True
        self._lock = threading.RLock()
        self._sources: dict[str, FrameSource] = {}
        self._infos: dict = {}
        self._jobs: dict[str, threading.Thread] = {}
        self.runs: dict = {}  # case -> the tracker run in progress there (app.ui.proposing.ProposeRun)
        self.sessions: dict[int, ClientSession] = {}
        # Other browsers are told of changes from here, never from inside the acting
        # session's lock: two reviewers acting at once would otherwise wait on each other.
        self._notifier = ThreadPoolExecutor(max_workers=1, thread_name_prefix="notify")
        self.server = viser.ViserServer(host=host, port=port, label="tiptrack review", verbose=verbose)
        self._own_hosts = own_hosts(host)
        # Before viser's own connect handlers, so that a refused page is sent nothing at all.
        self._websockets()._client_connect_cb.insert(0, self._check_origin)
        self._websockets().on_client_disconnect(lambda handle: self._refused.discard(handle.client_id))
        self.server.on_client_connect(self._connected)
        self.server.on_client_disconnect(self._disconnected)
        self.watcher = WorkspaceWatcher(self)

    # --- lifecycle ----------------------------------------------------------------
    @property
    def port(self) -> int:
        return self.server.get_port()

    @property
    def url(self) -> str:
        host = self.server.get_host()
        shown = "127.0.0.1" if host in ("0.0.0.0", "") else host
        if ":" in shown:
            shown = f"[{shown}]"
        return f"http://{shown}:{self.port}/"

    # --- access -------------------------------------------------------------------
    def _websockets(self):
        """viser's websocket server: the one place this module reaches into viser's internals
        (the Origin header and the remote address are not in its public API)."""
        return self.server._websock_server

    def _connection(self, client_id: int):
        return self._websockets()._live_connections.get(client_id)

    async def _check_origin(self, handle) -> None:
        connection = self._connection(handle.client_id)
        if connection is None:
            return
        headers = connection.request.headers if connection.request is not None else {}
        if origin_allowed(headers.get("Origin"), headers.get("Host"), self._own_hosts, self.port, self.allowed_origins):
            return
        self._refused.add(handle.client_id)
        print(f"tiptrack: refused a browser connection from a page of {headers.get('Origin')!r} "
              "(not this server's address)", flush=True)
        await connection.close(code=POLICY_VIOLATION, reason="origin not allowed")

    def remote_address(self, client_id: int) -> str:
        connection = self._connection(client_id)
        try:
            return str(connection.remote_address[0])
        except (AttributeError, TypeError, IndexError):
            return "unknown"

    def has_reviewers(self) -> bool:
        return bool(self.workspace.reviewers())

    def authenticate(self, secret: str):
        """The roster's reviewer who signs in with ``secret`` (their own, or a link of this run), or None."""
        secret = (secret or "").strip()
        reviewer = self.workspace.reviewer_by_secret(secret)
        if reviewer is None:
            name = self.links.reviewer_name(secret)
            reviewer = None if name is None else self.workspace.reviewer(name)
        return reviewer

    def issue_link_secret(self, reviewer_name: str) -> str:
        """A secret that signs ``reviewer_name`` in while this server runs (for the printed link)."""
        if self.workspace.reviewer(reviewer_name) is None:
            raise BadInputError(f"no reviewer named {reviewer_name!r} in this workspace's roster", "reviewer")
        return self.links.issue(reviewer_name)

    def _connected(self, client) -> None:
        if client.client_id in self._refused:
            return
        session = ClientSession(self, client)
        with self._lock:
            self.sessions[client.client_id] = session
        session.start()

    def _disconnected(self, client) -> None:
        with self._lock:
            session = self.sessions.pop(client.client_id, None)
        if session is not None:
            session.close()

    def stop(self) -> None:
        if not self.running:  # stopped already
            return
        self.running = False
        self.watcher.stop()
        self._notifier.shutdown(wait=True, cancel_futures=True)
        self.server.stop()
        with self._lock:
            sessions = list(self.sessions.values())
            self.sessions.clear()
        for session in sessions:  # their pending refreshes must not reach the closed workspace
            session.close()
        with self._lock:
            for source in self._sources.values():
                source.close()
                source.sequence.close()
            self._sources.clear()
        self.workspace.close()

    # --- shared data --------------------------------------------------------------
    def case_names(self) -> list[str]:
        return [info.name for info in self.workspace.cases()]

    def case_info(self, case: str):
        with self._lock:
            if case not in self._infos:
                self._infos[case] = self.workspace.case(case)
            return self._infos[case]

    def frames(self, case: str) -> FrameSource:
        """The shared, encoded-ahead frames of a case (opened on first use)."""
        from annotations.sequence import open_sequence

        with self._lock:
            source = self._sources.get(case)
            if source is None:
                source = FrameSource(open_sequence(self.case_info(case).sequence_path))
                self._sources[case] = source
            return source

    def sessions_on(self, case: str) -> list[ClientSession]:
        with self._lock:
            return [session for session in self.sessions.values() if session.case == case]

    def frames_changed(self, case: str, frames: list[int] | None, *, by=None, notice: str | None = None) -> None:
        """Tell every other browser on ``case`` (``frames`` None: any frame may have changed): each shows
        the new state of its open frame and timeline, with ``notice`` (who did what) when that frame changed.
        Two reviewers acting at the same moment still meet the store's revision check."""
        for session in self.sessions_on(case):
            if session is not by:
                self._notifier.submit(_tell, session, frames, notice)

    def cases_changed(self) -> None:
        """A case was imported or removed while the server runs: every browser's case list follows."""
        with self._lock:
            self._infos.clear()
            sessions = list(self.sessions.values())
        names = self.case_names()
        for session in sessions:
            self._notifier.submit(_tell_cases, session, names)

    # --- tracker runs -------------------------------------------------------------
    def tracker_names(self) -> list[str]:
        from app.ui import proposing

        return proposing.tracker_names()

    def default_tracker(self) -> str:
        from app.ui import proposing

        return proposing.default_tracker()

    def start_propose(self, case: str, tracker_name: str, *, started_by=None) -> bool:
        """Start a tracker run on ``case`` in the background; False when one is already running there."""
        from app.ui import proposing

        with self._lock:
            job = self._jobs.get(case)
            if job is not None and job.is_alive():
                return False
            job = threading.Thread(
                target=proposing.run, args=(self, case, tracker_name), name=f"propose-{case}", daemon=True
            )
            self._jobs[case] = job
        job.start()
        return True


def _tell(session, frames, notice) -> None:
    try:
        session.frames_changed(frames, notice=notice)
    except Exception as exc:  # a browser that just left: nothing to update
        print(f"tiptrack: could not update a browser: {exc}")


def _tell_cases(session, names) -> None:
    try:
        session.cases_changed(names)
    except Exception as exc:  # a browser that just left: nothing to update
        print(f"tiptrack: could not update a browser: {exc}")
