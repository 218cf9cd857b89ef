"""A training run with the human teacher: the loop waits for the page, stores the labels, shows where to give them."""

import threading
import time

from human_helpers import PageClient
from loop_configs import tiny_config
from rankrl.loop import Trainer
from rankrl.progress import TrainProgress


class Person:
    """Answers every query the page shows (frames in the order shown; pairs: left), until stopped."""

    def __init__(self, url: str):
        self.client = PageClient(url)
        self.answered = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                self._answer_open_queries()
            except OSError:  # the run ended and closed the page
                return
            time.sleep(0.02)

    def _answer_open_queries(self) -> None:
        status, state = self.client.get("/api/state")
        if status == 200 and state["state"] == "open":
            for query in state["queries"]:
                if query["entered"] is None:
                    body = {"ranking": list(range(1, query["k"] + 1))} if query["kind"] == "rank" else {"choice": "left"}
                    self.answered += self.client.post("/api/answer", {"query_id": query["query_id"], **body})[0] == 200
            self.client.post("/api/send")

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(5)


def test_a_run_waits_for_the_person_and_learns_from_the_labels(tmp_path, monkeypatch):
    statuses = []
    monkeypatch.setattr(TrainProgress, "status", lambda self, message: statuses.append(message))
    cfg = tiny_config(**{"teacher.kind": "human", "teacher.label_timeout_s": 30.0, "loop.total_steps": 400})
    trainer = Trainer(cfg, tmp_path / "run")
    person = Person(trainer.teacher.url)
    try:
        summary = trainer.run(progress_bar=False)
    finally:
        person.stop()
    feedback_iterations = 4 - cfg.loop.warmup_iterations
    assert summary["teacher"]["queries"] == feedback_iterations * cfg.loop.m == person.answered
    assert summary["labels"] == person.answered and summary["teacher"]["answered_queries"] == person.answered
    assert summary["teacher"]["label_audited"] >= 1  # the label audit ran on the person's answers
    waits = [s for s in statuses if s is not None]
    assert waits and all(s.startswith(f"waiting for labels at {trainer.teacher.url}") for s in waits)
    assert statuses[-1] is None
