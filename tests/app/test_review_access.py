"""Who reaches the review server, without a browser: the websocket's Origin, the token's length,
the sign-in guard, and the sign-in a workspace gives its one person on `tiptrack serve`."""

from __future__ import annotations

import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
import viser
import websockets.exceptions
import websockets.sync.client

from annotations.errors import BadInputError
from annotations.roster import REVIEWER, Role
from annotations.store import Workspace
from app.cli import main
from app.ui.server import ReviewApp, access_token, origin_allowed, own_hosts
from app.ui.sign_in import SignInGuard, sign_in_link
from labelled_case import write_case

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def workspace(tmp_path):
    case = write_case(tmp_path / "case")
    assert main(["import", str(tmp_path / "ws"), "--sequence", str(case["sequence"]), "--a", str(case["a"]),
                 "--b", str(case["b"]), "--case", "run1"]) == 0
    return tmp_path / "ws"


# --- the Origin -----------------------------------------------------------------------
def test_only_pages_of_this_server_may_open_its_websocket():
    hosts = own_hosts("127.0.0.1")
    for origin in ("http://127.0.0.1:8080", "http://localhost:8080", "http://[::1]:8080", "http://LOCALHOST:8080/"):
        assert origin_allowed(origin, "127.0.0.1:8080", hosts, 8080), origin
    for origin in ("http://evil.example.com", "http://evil.example.com:8080", "http://127.0.0.1:8081", "null", "",
                   None, "file://", "http://127.0.0.1:8080/page", "javascript:alert(1)", "http://127.0.0.1:99999"):
        assert not origin_allowed(origin, "127.0.0.1:8080", hosts, 8080), origin
    # DNS rebinding: a name that now points here is still not this server's page.
    assert not origin_allowed("http://evil.example.com:8080", "evil.example.com:8080", hosts, 8080)
    # An address the browser connected to cannot be rebound: a page served from it is ours.
    assert origin_allowed("http://10.20.30.40:8080", "10.20.30.40:8080", own_hosts("0.0.0.0"), 8080)
    assert not origin_allowed("http://10.20.30.40:8080", "127.0.0.1:8080", own_hosts("0.0.0.0"), 8080)
    assert origin_allowed("https://review.example.org", "review.example.org", hosts, 8080,
                          ("https://review.example.org",))


def viser_socket(app, origin):
    url = app.url.replace("http://", "ws://")
    return websockets.sync.client.connect(url, origin=origin, subprotocols=[f"viser-v{viser.__version__}"],
                                          open_timeout=30, close_timeout=5)


def test_a_websocket_from_another_origin_is_closed_before_it_gets_anything(workspace):
    app = ReviewApp(workspace, host="127.0.0.1", port=0)
    try:
        received = []
        with viser_socket(app, "http://evil.example.com") as evil:
            with pytest.raises(websockets.exceptions.ConnectionClosed) as closed:
                while True:
                    received.append(evil.recv(timeout=30))
        assert closed.value.rcvd.code == 1008
        assert received == []  # not even viser's replay marker: closed before any message
        assert app.sessions == {}
        # The server's own page is let in: it gets viser's replay marker, and its websocket stays
        # open, waiting for the page's camera.
        with viser_socket(app, app.url.rstrip("/")) as own:
            assert own.recv(timeout=30)
            with pytest.raises(TimeoutError):
                own.recv(timeout=2)
    finally:
        app.stop()


def test_an_allowed_origin_must_be_one():
    with pytest.raises(BadInputError, match="not an origin"):
        ReviewApp.__new__(ReviewApp).__init__("unused", allowed_origins=("review.example.org",))


# --- the token ---------------------------------------------------------------------------
def test_tokens_shorter_than_16_characters_are_refused(workspace, capsys):
    with pytest.raises(BadInputError, match="at least 16 characters"):
        access_token("0.0.0.0", "x")
    with pytest.raises(BadInputError, match="at least 16 characters"):
        ReviewApp(workspace, host="127.0.0.1", port=0, token="open-sesame")
    generated, was_generated = access_token("0.0.0.0", None)
    assert was_generated and len(generated) >= 32
    assert access_token("127.0.0.1", None) == (None, False)
    assert main(["serve", str(workspace), "--port", "0", "--token", "short"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "at least 16 characters" in err[0] and "--token" in err[0]


# --- the guard ---------------------------------------------------------------------------
def test_failed_sign_ins_lock_an_address_out_for_the_window():
    now = [1000.0]
    guard = SignInGuard(max_failures=5, max_total=8, window_s=60.0, clock=lambda: now[0])
    for _ in range(5):
        assert guard.wait_s("10.0.0.1") == 0
        guard.failed("10.0.0.1")
        now[0] += 1.0
    assert guard.wait_s("10.0.0.1") == pytest.approx(55.0)
    assert guard.wait_s("10.0.0.2") == 0  # another address is not locked out by the first one
    for _ in range(3):
        guard.failed("10.0.0.2")
    assert guard.wait_s("10.0.0.3") > 0  # too many in all: everyone waits
    now[0] += 60.0
    assert guard.wait_s("10.0.0.1") == 0 and guard.wait_s("10.0.0.3") == 0
    guard.failed("10.0.0.1")
    guard.succeeded("10.0.0.1")
    assert guard.failures("10.0.0.1") == 0


# --- serve and its one reviewer -------------------------------------------------------------
def run_serve(workspace, log):
    with open(log, "w") as output:
        process = subprocess.Popen([sys.executable, "-m", "app", "serve", str(workspace), "--port", "0"], cwd=REPO,
                                   stdout=output, stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and process.poll() is None:
        text = log.read_text()
        if re.search(r"^sign in", text, re.MULTILINE) or "reviewers: each signs in" in text:
            return process, text
        time.sleep(0.1)
    process.kill()
    raise AssertionError(f"serve printed no sign-in line:\n{log.read_text()}")


def test_serve_gives_a_workspace_without_a_roster_one_reviewer_and_a_link(workspace, tmp_path):
    process, text = run_serve(workspace, tmp_path / "first.log")
    process.kill()
    process.wait(timeout=30)
    url = re.search(r"review UI: (http://\S+)", text).group(1)
    key = re.search(r"sign-in key of .+ \(shown once, keep it\): (\S+)", text).group(1)
    assert f"sign in: {sign_in_link(url, key=key)}" in text
    with Workspace.open(workspace) as opened:
        (reviewer,) = opened.reviewers()
        assert reviewer.roles_on("run1") == {"reviewer", "adjudicator"}
        assert opened.reviewer_by_secret(key).name == reviewer.name

    # Started again, the one reviewer gets a link of this run (their own key is not shown again).
    process, text = run_serve(workspace, tmp_path / "second.log")
    process.kill()
    process.wait(timeout=30)
    link = re.search(r"sign in as (.+) \(this link works while this server runs\): (\S+)", text)
    assert link and link.group(1) == reviewer.name and key not in text
    with Workspace.open(workspace) as opened:
        assert len(opened.reviewers()) == 1

    with Workspace.open(workspace) as opened:
        opened.add_reviewer("dr_b", [Role(REVIEWER)])
    process, text = run_serve(workspace, tmp_path / "third.log")
    process.kill()
    process.wait(timeout=30)
    assert "2 reviewers: each signs in with their own key or link" in text and "?key=" not in text


def test_a_link_of_this_run_signs_its_reviewer_in_while_the_server_runs(workspace):
    with Workspace.open(workspace) as opened:
        _, own = opened.add_reviewer("dr_solo", [Role(REVIEWER)])
    app = ReviewApp(workspace, host="127.0.0.1", port=0)
    try:
        secret = app.issue_link_secret("DR_SOLO")
        assert app.authenticate(secret).name == "dr_solo" and app.authenticate(own).name == "dr_solo"
        assert app.authenticate(secret[:-2]) is None and app.authenticate("") is None
        with Workspace.open(workspace) as opened:
            assert opened.reviewer_by_secret(secret) is None  # never stored
    finally:
        app.stop()
    again = ReviewApp(workspace, host="127.0.0.1", port=0)
    try:
        assert again.authenticate(secret) is None and again.authenticate(own).name == "dr_solo"
    finally:
        again.stop()
