"""The labelling server over plain HTTP: the token, malformed and replayed submissions, images, timeouts."""

import http.client
import json
import threading

import pytest

import rankrl.teachers.human.server as server_module
from human_helpers import Answering, PageClient, frame_query


def answer_all(client, state, payloads):
    for query, payload in zip(state["queries"], payloads):
        status, body = client.post("/api/answer", {"query_id": query["query_id"], **payload})
        assert status == 200, body
    assert client.post("/api/send") == (200, {"sent": len(payloads)})


def test_a_wrong_or_missing_token_is_refused(human_teacher):
    teacher = human_teacher()
    waiting = Answering(teacher, [frame_query("q0", 3)])
    good = PageClient(teacher.url)
    good.wait_open(1)
    for client in (PageClient(teacher.url, token="wrong-token"), PageClient(teacher.url, token="")):
        for method, path in [
            ("GET", "/"),
            ("GET", "/page/app.js"),
            ("GET", "/api/state"),
            ("GET", "/api/image?query=q0&frame=1"),
            ("POST", "/api/answer"),
            ("POST", "/api/send"),
        ]:
            status, body = client.request(method, path, {"query_id": "q0", "ranking": [1, 2, 3]} if method == "POST" else None)
            assert status == 403, (path, status)
            assert "wrong token" in body["error"]
    assert good.get("/api/state")[1]["left"] == 1  # nothing was stored by the refused requests
    # the token also works as ?token= (how the browser opens the page and its assets)
    status, page = PageClient(teacher.url, token="").get("/?token=" + good.token)
    assert status == 200 and b"page/app.js?token=" + good.token.encode() in page
    assert PageClient(teacher.url, token="").get("/page/app.js?token=" + good.token)[0] == 200
    answer_all(good, good.get("/api/state")[1], [{"ranking": [1, 2, 3]}])
    assert waiting.join()[0].answered


def test_malformed_rankings_are_refused_with_a_clear_message(human_teacher):
    teacher = human_teacher()
    query = frame_query("q0", 4)
    waiting = Answering(teacher, [query])
    client = PageClient(teacher.url)
    client.wait_open(1)
    cases = [
        ({"query_id": "q0", "ranking": [2, 2, 1, 3]}, 400, "ranking repeats frame 2"),
        ({"query_id": "q0", "ranking": [2, 1, 3]}, 400, "ranking has 3 entries but the query has 4 frames"),
        ({"query_id": "q9", "ranking": [1, 2, 3, 4]}, 400, "unknown query id 'q9'"),
        ({"query_id": "q0", "choice": "left"}, 400, "is a rank query"),
    ]
    for payload, status, words in cases:
        got, body = client.post("/api/answer", payload)
        assert got == status and words in body["error"], body
    got, body = client.request("POST", "/api/answer", raw=b"{not json")
    assert got == 400 and body["error"] == "the body is not valid JSON"
    got, body = client.request("POST", "/api/answer", raw=b"x" * 70_000)
    assert got == 413
    assert client.get("/api/state")[1]["left"] == 1
    answer_all(client, client.get("/api/state")[1], [{"ranking": [4, 1, 3, 2]}])
    result = waiting.join()[0]
    order = result.shown_order
    assert result.ranking == [order[3], order[0], order[2], order[1]] and result.raw == "4 > 1 > 3 > 2"


def test_a_resubmitted_answer_is_not_stored_twice(human_teacher):
    teacher = human_teacher()
    waiting = Answering(teacher, [frame_query("q0", 3), frame_query("q1", 2, "pair")])
    client = PageClient(teacher.url)
    client.wait_open(2)
    assert client.post("/api/answer", {"query_id": "q0", "ranking": [3, 1, 2]})[0] == 200
    status, body = client.post("/api/answer", {"query_id": "q0", "ranking": [3, 1, 2]})
    assert status == 409 and "already answered" in body["error"]
    assert client.post("/api/answer", {"query_id": "q1", "choice": "left"})[0] == 200
    assert client.post("/api/send")[0] == 200
    status, body = client.post("/api/send")
    assert status == 409 and "no labels to send" in body["error"]
    results = waiting.join()
    status, body = client.post("/api/answer", {"query_id": "q0", "ranking": [1, 2, 3]})
    assert status == 409 and "takes no more answers" in body["error"]
    assert [r.query_id for r in results] == ["q0", "q1"] and all(r.answered for r in results)
    counters = teacher.counters()
    assert counters["queries"] == 2 and counters["answered_queries"] == 2 and counters["teacher_requests"] == 2


def test_undo_withdraws_the_last_answer_before_it_is_stored(human_teacher):
    teacher = human_teacher()
    waiting = Answering(teacher, [frame_query("q0", 2, "pair"), frame_query("q1", 2, "pair")])
    client = PageClient(teacher.url)
    client.wait_open(2)
    client.post("/api/answer", {"query_id": "q0", "choice": "left"})
    client.post("/api/answer", {"query_id": "q1", "choice": "left"})
    assert client.post("/api/undo") == (200, {"undone": "q1"})
    assert client.post("/api/answer", {"query_id": "q1", "skip": True})[0] == 200
    assert client.post("/api/send")[0] == 200
    first, second = waiting.join()
    assert first.answered and second.abstained and second.reason == "skip"
    assert client.post("/api/undo")[0] == 409  # sent: nothing left to undo
    assert teacher.counters()["reasons"] == {"skip": 1}


def test_a_timeout_abstains_and_keeps_the_answers_given(human_teacher):
    teacher = human_teacher(label_timeout_s=0.6)
    waiting = Answering(teacher, [frame_query("q0", 3), frame_query("q1", 3)])
    client = PageClient(teacher.url)
    client.wait_open(2)
    assert client.post("/api/answer", {"query_id": "q0", "ranking": [1, 2, 3]})[0] == 200  # never sent
    first, second = waiting.join(10)
    assert first.answered and first.ranking == first.shown_order
    assert second.abstained and second.reason == "timeout" and second.requests == 0
    status, body = client.post("/api/answer", {"query_id": "q1", "ranking": [1, 2, 3]})
    assert status == 409 and "timed out" in body["error"]
    counters = teacher.counters()
    assert counters["abstained_queries"] == 1 and counters["reasons"] == {"timeout": 1}
    # nobody at the page at all: every query abstains and the caller goes on
    results = human_teacher(label_timeout_s=0.2).answer([frame_query("q2", 2, "pair")])
    assert results[0].abstained and results[0].reason == "timeout"


def test_images_are_served_from_memory_and_nothing_else_is(human_teacher, tmp_path):
    teacher = human_teacher(cache_dir=tmp_path / "cache")
    query = frame_query("q0", 3)
    waiting = Answering(teacher, [query])
    client = PageClient(teacher.url)
    state = client.wait_open(1)
    order = None
    for frame in (1, 2, 3):
        status, jpeg = client.get(f"/api/image?query=q0&frame={frame}")
        assert status == 200 and jpeg[:2] == b"\xff\xd8"
        order = (order or []) + [query.jpegs.index(jpeg)]
    assert client.get("/api/image?query=q0&frame=4")[0] == 404
    assert client.get("/api/image?query=q0&frame=x")[0] == 400
    assert client.get("/api/image?query=other&frame=1")[0] == 404
    for path in ("/page/../server.py", "/page/teacher.py", "/etc/passwd", "/page/%2e%2e/server.py"):
        assert client.get(path)[0] == 404
    assert str(tmp_path) not in json.dumps(state) and "/home" not in json.dumps(state)
    answer_all(client, state, [{"skip": True}])
    result = waiting.join()[0]
    assert result.shown_order == order  # frame j on the page is query position shown_order[j - 1]


def test_the_server_binds_to_loopback_by_default(human_teacher):
    teacher = human_teacher()
    assert teacher.server._httpd.server_address[0] == "127.0.0.1"
    assert teacher.url.startswith(f"http://127.0.0.1:{teacher.server.port}/?token=")
    assert len(teacher.server.token) >= 32
    other = human_teacher()
    assert other.server.token != teacher.server.token and other.server.port != teacher.server.port


def test_a_busy_port_is_a_config_error(human_teacher):
    from rankrl.errors import ConfigError

    teacher = human_teacher()
    with pytest.raises(ConfigError, match=r"teacher\.port.*a free port"):
        human_teacher(port=teacher.server.port)


def test_the_token_is_never_logged(human_teacher, caplog):
    import logging

    caplog.set_level(logging.DEBUG)
    teacher = human_teacher(label_timeout_s=0.5)
    waiting = Answering(teacher, [frame_query("q0", 3), frame_query("q1", 3)])
    client = PageClient(teacher.url)
    client.wait_open(2)
    client.get("/?token=" + client.token)
    client.post("/api/answer", {"query_id": "q0", "ranking": [3, 2, 1]})
    PageClient(teacher.url, token="bad").get("/api/state")
    waiting.join()  # q1 times out: a warning is logged
    assert "GET /api/state" in caplog.text and "abstain" in caplog.text  # requests and warnings were logged
    assert client.token not in caplog.text


def raw_request(client, method, path, headers, body=b""):
    """(status, JSON) of a request written by hand: any header, any length, any body."""
    conn = http.client.HTTPConnection(client.base.removeprefix("http://"), timeout=5)
    try:
        conn.putrequest(method, path, skip_host="Host" in headers, skip_accept_encoding=True)
        for name, value in {"X-Rankrl-Token": client.token, **headers}.items():
            conn.putheader(name, value)
        conn.endheaders()
        if body:
            threading.Thread(target=_send_quietly, args=(conn.sock, body), daemon=True).start()
        response = conn.getresponse()
        return response.status, json.loads(response.read())
    finally:
        conn.close()


def _send_quietly(sock, body):
    try:
        sock.sendall(body)
    except OSError:  # the server answered and closed without reading it all: as it should
        pass


def test_bad_requests_get_a_4xx_and_never_a_traceback(human_teacher, capfd, monkeypatch):
    teacher = human_teacher()
    waiting = Answering(teacher, [frame_query("q0", 3)])
    client = PageClient(teacher.url)
    client.wait_open(1)
    json_post = {"Content-Type": "application/json"}
    deep = b"[" * 30_000 + b"]" * 30_000
    cases = [
        ("GET", "/api/image?query=q0&frame=%C2%B2", {}, b"", 400, "frame must be a frame number, got '\u00b2'"),
        ("GET", "/api/image?query=q0&frame=99999999999999999999", {}, b"", 400, "frame must be a frame number"),
        ("POST", "/api/answer", {**json_post, "Content-Length": str(len(deep))}, deep, 400, "nested too deeply"),
        ("POST", "/api/answer", {**json_post, "Content-Length": "-5"}, b"{}", 400, "bad Content-Length '-5'"),
        ("POST", "/api/answer", {**json_post, "Content-Length": "-1"}, b"x" * 2_000_000, 400, "bad Content-Length '-1'"),
        ("POST", "/api/answer", {**json_post, "Content-Length": "5_0"}, b"{}", 400, "bad Content-Length '5_0'"),
        ("POST", "/api/answer", {**json_post, "Content-Length": "70000"}, b"x" * 70_000, 413, "at most 65536"),
        ("POST", "/api/answer", {"Content-Type": "text/plain", "Content-Length": "2"}, b"{}", 415, "application/json"),
        ("POST", "/api/answer", {**json_post, "Content-Length": "2"}, b"[]", 400, "a JSON object with a string"),
    ]
    for method, path, headers, body, status, words in cases:
        got, answer = raw_request(client, method, path, headers, body)
        assert got == status and words in answer["error"], (path, headers, got, answer)
    # a body shorter than announced: the connection is given up on, with an answer
    monkeypatch.setattr(server_module._Handler, "timeout", 0.5)
    got, answer = raw_request(client, "POST", "/api/answer", {**json_post, "Content-Length": "100"}, b"{}")
    assert got == 408 and "did not arrive: 100 bytes were announced" in answer["error"]
    assert client.get("/api/state")[1]["left"] == 1  # nothing was stored, and the server still answers
    answer_all(client, client.get("/api/state")[1], [{"ranking": [1, 2, 3]}])
    assert waiting.join()[0].answered
    assert "Traceback" not in capfd.readouterr().err


def test_a_foreign_host_or_origin_is_refused_even_with_the_token(human_teacher):
    teacher = human_teacher()
    waiting = Answering(teacher, [frame_query("q0", 3)])
    client = PageClient(teacher.url)
    client.wait_open(1)
    port = teacher.server.port
    for host in ("evil.example", f"evil.example:{port}", f"127.0.0.1:{port + 1}", f"127.0.0.2.evil.example:{port}", ""):
        status, body = raw_request(client, "GET", "/api/state", {"Host": host})
        assert status == 403 and "does not name this machine" in body["error"], host
    for host in (f"127.0.0.1:{port}", f"localhost:{port}", f"LOCALHOST:{port}", "127.0.0.1"):
        assert raw_request(client, "GET", "/api/state", {"Host": host})[0] == 200, host
    answer = json.dumps({"query_id": "q0", "ranking": [3, 2, 1]}).encode()
    posting = {"Content-Type": "application/json", "Content-Length": str(len(answer))}
    for origin in ("http://evil.example", f"http://localhost:{port}", "null"):
        status, body = raw_request(client, "POST", "/api/answer", {**posting, "Origin": origin}, answer)
        assert status == 403 and "another site" in body["error"], origin
    status, body = raw_request(client, "POST", "/api/answer", {**posting, "Sec-Fetch-Site": "cross-site"}, answer)
    assert status == 403
    # a cross-site "simple" request (text/plain, no preflight) from a browser is refused whatever it carries
    status, _ = raw_request(client, "POST", "/api/answer?token=" + client.token, {
        "Content-Type": "text/plain", "Content-Length": str(len(answer)), "Origin": "http://evil.example"}, answer)
    assert status == 403
    assert client.get("/api/state")[1]["left"] == 1  # none of them was stored
    status, _ = raw_request(client, "POST", "/api/answer", {**posting, "Origin": f"http://127.0.0.1:{port}"}, answer)
    assert status == 200  # the page's own origin
    assert client.post("/api/send")[0] == 200
    assert waiting.join()[0].raw == "3 > 2 > 1"
