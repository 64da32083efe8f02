"""Signing in to the review UI: who a browser is, before it sees anything of the workspace.

Every browser signs in with a reviewer's personal secret (the roster's, ``annotations.roster``),
on loopback too; off loopback it first enters the server's access token. Either may come in
the link (``http://host:port/?key=SECRET``, ``?token=T&key=S``): the page moves them into the
browser's localStorage and out of the address bar (the history entry is replaced), so a
reload signs in again without them. A key typed in is remembered the same way; Sign out
forgets it. The link uses the query, not the fragment: viser's client builds its websocket
address from the whole page address, and a fragment there makes every connection fail.
So the key reaches this server in the page request, which viser does not log; a proxy in
front may (docs/security.md).

Failed attempts are answered after ``FAILURE_DELAY_S`` each, and an address with
``MAX_FAILURES`` of them within ``WINDOW_S`` (or the whole server with ``MAX_FAILURES_TOTAL``)
is refused until the oldest leaves the window: a wrong token could be retried 5000 times a
second before.
"""

from __future__ import annotations

import hashlib
import hmac
import threading
import time
from collections import deque
from typing import Callable

from annotations.errors import TiptrackError
from annotations.roster import MIN_SECRET_LENGTH, hash_secret, new_secret
from app.ui.plain_text import html_lines, html_text

KEY_ITEM = "tiptrack.key"
TOKEN_ITEM = "tiptrack.token"
# viser keeps the items its LocalStorageHandle reads under this prefix (client MessageHandler.tsx);
# the page script below writes the link's values where ``client.local_storage`` finds them.
VISER_STORAGE_PREFIX = "viser-user:"

FAILURE_DELAY_S = 1.0
MAX_FAILURES = 5
MAX_FAILURES_TOTAL = 30
WINDOW_S = 60.0
STORAGE_TIMEOUT_S = 15.0

KEY_FIELD, KEY_BUTTON = "Personal key", "Sign in"  # no hyphen: viser breaks labels after one (<wbr>)
TOKEN_FIELD, TOKEN_BUTTON = "Access token", "Enter"
WRONG_KEY, WRONG_TOKEN = "Wrong sign-in key.", "Wrong token."

LINK_SCRIPT = """
(function () {
  var params = new URLSearchParams(window.location.search);
  var found = false;
  [["key", "%(prefix)s%(key)s"], ["token", "%(prefix)s%(token)s"]].forEach(function (pair) {
    var value = params.get(pair[0]);
    if (value) {
      try { window.localStorage.setItem(pair[1], value); } catch (error) {}
      params.delete(pair[0]);
      found = true;
    }
  });
  if (found) {
    var rest = params.toString();
    window.history.replaceState(null, "", window.location.pathname + (rest ? "?" + rest : "") + window.location.hash);
  }
  if (window.__tiptrackEnterSubmits) { return; }
  window.__tiptrackEnterSubmits = true;
  var buttons = {"%(key_field)s": "%(key_button)s", "%(token_field)s": "%(token_button)s"};
  document.addEventListener("keydown", function (event) {
    if (event.key !== "Enter" || !(event.target instanceof HTMLInputElement)) { return; }
    var row = event.target.closest(".mantine-Flex-root");
    var label = row && row.querySelector("p, label");
    var name = label && buttons[label.textContent.trim()];
    if (!name) { return; }
    // After the field's last keystroke has gone out (viser sends input at most every 50 ms).
    window.setTimeout(function () {
      var button = Array.from(document.querySelectorAll("button")).find(function (b) {
        return b.textContent.trim() === name;
      });
      if (button) { button.click(); }
    }, 150);
  });
})();
""" % {"prefix": VISER_STORAGE_PREFIX, "key": KEY_ITEM, "token": TOKEN_ITEM, "key_field": KEY_FIELD,
       "key_button": KEY_BUTTON, "token_field": TOKEN_FIELD, "token_button": TOKEN_BUTTON}


def sign_in_link(url: str, key: str | None = None, token: str | None = None) -> str:
    """``url`` with the key (and the access token) in its query, for the page to take them."""
    from urllib.parse import quote

    parts = [f"token={quote(token, safe='')}"] if token else []
    parts += [f"key={quote(key, safe='')}"] if key else []
    return url.rstrip("/") + "/?" + "&".join(parts) if parts else url


def run_javascript(client, source: str) -> None:
    """Run ``source`` in one browser's page (viser's message for it, as viser loads plotly with)."""
    from viser import _messages

    client._websock_connection.queue_message(_messages.RunJavascriptMessage(source=source))
    client.flush()


class SignInGuard:
    """Counts failed sign-ins per remote address (and in all) within a sliding window."""

    def __init__(self, max_failures: int = MAX_FAILURES, max_total: int = MAX_FAILURES_TOTAL,
                 window_s: float = WINDOW_S, clock: Callable[[], float] = time.monotonic):
        self.max_failures, self.max_total, self.window_s, self.clock = max_failures, max_total, window_s, clock
        self._failures: dict[str, deque] = {}
        self._all: deque = deque()
        self._lock = threading.Lock()

    def _trim(self, times: deque, now: float) -> None:
        while times and now - times[0] >= self.window_s:
            times.popleft()

    def wait_s(self, address: str) -> float:
        """0 when ``address`` may try now, else the seconds until it may."""
        with self._lock:
            now = self.clock()
            mine = self._failures.setdefault(address, deque())
            self._trim(mine, now)
            self._trim(self._all, now)
            waits = [0.0]
            if len(mine) >= self.max_failures:
                waits.append(self.window_s - (now - mine[0]))
            if len(self._all) >= self.max_total:
                waits.append(self.window_s - (now - self._all[0]))
            return max(waits)

    def failed(self, address: str) -> None:
        with self._lock:
            now = self.clock()
            self._failures.setdefault(address, deque()).append(now)
            self._all.append(now)

    def failures(self, address: str) -> int:
        """Failed attempts of ``address`` within the window."""
        with self._lock:
            mine = self._failures.get(address, deque())
            self._trim(mine, self.clock())
            return len(mine)

    def succeeded(self, address: str) -> None:
        with self._lock:
            self._failures.pop(address, None)


class SignInLinks:
    """Sign-in secrets made by this server for one run (a one-reviewer workspace's printed link).

    Kept in memory as hashes only; they stop working when the server stops, unlike the
    reviewer's own secret.
    """

    def __init__(self) -> None:
        self._names: dict[str, str] = {}

    def issue(self, reviewer_name: str) -> str:
        secret = new_secret()
        self._names[hash_secret(secret)] = reviewer_name
        return secret

    def reviewer_name(self, secret: str) -> str | None:
        if len(secret) < MIN_SECRET_LENGTH:
            return None
        digest = hash_secret(secret)
        for known, name in self._names.items():
            if hmac.compare_digest(known, digest):
                return name
        return None


def token_matches(given: str, token: str) -> bool:
    return hmac.compare_digest(hashlib.sha256(given.strip().encode()).digest(), hashlib.sha256(token.encode()).digest())


class SignInGate:
    """The first thing a browser sees: the access token (when the server has one), then the key."""

    def __init__(self, session, on_signed_in: Callable[[object], None]):
        self.session = session
        self.app = session.app
        self.client = session.client
        self.on_signed_in = on_signed_in
        self.handles: list = []
        self._busy = threading.Lock()

    @property
    def busy(self) -> bool:
        """Whether an attempt of this browser is being checked (or answered after its delay)."""
        return self._busy.locked()

    @property
    def address(self) -> str:
        return self.app.remote_address(self.client.client_id)

    # --- flow ---------------------------------------------------------------------
    def start(self) -> None:
        run_javascript(self.client, LINK_SCRIPT)
        if self.app.token is None:
            self._key_stage()
            return
        stored = self._stored(TOKEN_ITEM)
        if stored and self._try(lambda: token_matches(stored, self.app.token), WRONG_TOKEN, TOKEN_ITEM):
            self._key_stage()
        else:
            self._form(TOKEN_FIELD, TOKEN_BUTTON, "**tiptrack review** - this server needs its access token.",
                       "printed by tiptrack serve when it started", self._enter_token,
                       "" if not stored else "The saved access token does not open this server.")

    def _key_stage(self) -> None:
        if not self.app.has_reviewers():
            self._form(None, None, "**tiptrack review** - this workspace has no reviewers yet: add one with "
                       "`tiptrack reviewers add`, then reload this page.", None, None, "")
            return
        stored = self._stored(KEY_ITEM)
        reviewer = None
        if stored:
            reviewer = self._try(lambda: self.app.authenticate(stored), WRONG_KEY, KEY_ITEM)
        if reviewer is not None:
            self._done(reviewer)
            return
        self._form(KEY_FIELD, KEY_BUTTON, "**tiptrack review** - sign in with your personal key (from "
                   "`tiptrack reviewers add`, or the link `tiptrack serve` printed).",
                   "your personal sign-in key; it is remembered in this browser", self._enter_key,
                   "" if not stored else "The saved sign-in key no longer works here; enter yours.")

    def _enter_token(self, value: str) -> None:
        if self._try(lambda: token_matches(value, self.app.token), WRONG_TOKEN):
            self.client.local_storage.set_item(TOKEN_ITEM, value.strip())
            self._clear()
            self._key_stage()

    def _enter_key(self, value: str) -> None:
        reviewer = self._try(lambda: self.app.authenticate(value), WRONG_KEY)
        if reviewer is not None:
            self.client.local_storage.set_item(KEY_ITEM, value.strip())
            self._done(reviewer)

    def _done(self, reviewer) -> None:
        self._clear()
        self.on_signed_in(reviewer)

    # --- attempts -----------------------------------------------------------------
    def _try(self, check: Callable[[], object], wrong: str, stored_item: str | None = None):
        """``check()`` under the guard; a falsy answer is a failed attempt, told (``wrong``) after the
        delay, and the browser forgets ``stored_item`` when that was what it tried."""
        wait = self.app.guard.wait_s(self.address)
        if wait > 0:
            self._say(f"Too many failed sign-ins; try again in {wait:.0f} s.")
            return None
        try:
            result = check()
        except TiptrackError as exc:  # the workspace could not be read
            self._say(f"Cannot sign in: {exc}")
            return None
        if result:
            self.app.guard.succeeded(self.address)
            return result
        self.app.guard.failed(self.address)
        if stored_item is not None:
            self.client.local_storage.remove_item(stored_item)
        time.sleep(FAILURE_DELAY_S)
        self._say(wrong)
        return None

    # --- widgets ------------------------------------------------------------------
    _message = None

    def _form(self, field_label, button_label, note, hint, submit, message) -> None:
        gui = self.client.gui
        self._clear()
        self.handles.append(gui.add_markdown(note))
        if field_label is not None:
            field = gui.add_text(field_label, initial_value="", hint=hint)
            button = gui.add_button(button_label)
            self.handles += [field, button]

            @button.on_click
            def _(_event) -> None:
                if not self._busy.acquire(blocking=False):
                    return  # one attempt at a time per browser
                try:
                    submit(field.value)
                finally:
                    self._busy.release()

        self._message = gui.add_html(html_lines(html_text(message)) if message else "")
        self.handles.append(self._message)

    def _say(self, text: str) -> None:
        if self._message is not None:
            self._message.content = html_lines(html_text(text))

    def _clear(self) -> None:
        for handle in self.handles:
            handle.remove()
        self.handles = []
        self._message = None

    def _stored(self, item: str) -> str | None:
        try:
            value = self.client.local_storage.get_item(item, timeout=STORAGE_TIMEOUT_S)
        except (RuntimeError, TimeoutError):  # storage blocked in this browser, or it left
            return None
        return value.strip() if isinstance(value, str) and value.strip() else None
