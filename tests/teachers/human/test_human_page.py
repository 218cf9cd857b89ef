"""The labelling page in a real headless Chromium (Selenium + Debian's chromedriver).

Each test ranks or compares frames the way a person would (keys, drags, clicks, buttons)
and checks the ranking the teacher returns against the order entered: answers that survive
an interruption, Backspace, an explicit order before Enter, the end of labelling, the time
on screen, skip versus can't tell, the frames' size and enlargement, and requests from
another site (DNS rebinding included) or malformed ones.
"""

import shutil
import time

import pytest
from selenium.common.exceptions import StaleElementReferenceException
from selenium.webdriver.common.action_chains import ActionChains
from selenium.webdriver.common.by import By
from selenium.webdriver.common.keys import Keys
from selenium.webdriver.support.ui import WebDriverWait

from human_helpers import Answering, PageClient, frame_query, start_chromium

pytestmark = pytest.mark.browser

# The order to enter, in the page's frame numbers (best first), per K.
ENTERED = {2: [2, 1], 4: [3, 1, 4, 2], 5: [4, 2, 5, 1, 3]}


def wait(browser, condition, timeout=10):
    """Poll ``condition`` until it holds (the page re-renders as answers arrive: stale elements retry)."""
    waiter = WebDriverWait(browser, timeout, poll_frequency=0.05, ignored_exceptions=[StaleElementReferenceException])
    return waiter.until(lambda _: condition())


def tiles(browser):
    return browser.find_elements(By.CSS_SELECTOR, "#frames .tile")


def row_order(browser):
    return [int(t.get_attribute("data-frame")) for t in tiles(browser)]


def open_page(browser, teacher, k):
    browser.get(teacher.url)
    wait(browser, lambda: len(tiles(browser)) == k and all(
        browser.execute_script("return arguments[0].querySelector('img').complete", t) for t in tiles(browser)
    ))


def press(browser, keys):
    ActionChains(browser).send_keys(keys).perform()


def button(browser, label):
    quoted = f'"{label}"' if "'" in label else f"'{label}'"
    found = browser.find_elements(By.XPATH, f"//button[starts-with(normalize-space(.), {quoted})]")
    return found[0] if found else None


def send_when_all_answered(browser, by_key):
    wait(browser, lambda: button(browser, "Send labels") is not None)
    if by_key:
        press(browser, Keys.ENTER)
    else:
        button(browser, "Send labels").click()


def expected_ranking(result, entered):
    return [result.shown_order[n - 1] for n in entered]


@pytest.mark.parametrize("k", [2, 4, 5])
def test_rank_by_keyboard(browser, human_teacher, k):
    teacher = human_teacher()
    waiting = Answering(teacher, [frame_query(f"keys-{k}", k)])
    open_page(browser, teacher, k)
    assert f"1 of 1 query left in this iteration" in browser.find_element(By.ID, "status").text
    entered = ENTERED[k]
    for n in entered:
        press(browser, str(n))
    assert row_order(browser) == entered
    press(browser, Keys.ENTER)
    send_when_all_answered(browser, by_key=True)
    result = waiting.join()[0]
    assert result.ranking == expected_ranking(result, entered)
    assert result.raw == " > ".join(map(str, entered))


@pytest.mark.parametrize("k", [2, 4, 5])
def test_rank_by_drag(browser, human_teacher, k):
    teacher = human_teacher()
    waiting = Answering(teacher, [frame_query(f"drag-{k}", k)])
    open_page(browser, teacher, k)
    entered = ENTERED[k]
    for place, frame in enumerate(entered):
        if row_order(browser)[place] == frame:
            continue
        source = next(t for t in tiles(browser) if t.get_attribute("data-frame") == str(frame))
        target = tiles(browser)[place]
        # drop on the left half of the frame now at `place`: the dragged frame goes before it
        ActionChains(browser).click_and_hold(source).move_to_element_with_offset(
            target, -target.size["width"] // 4, 0
        ).release().perform()
        assert row_order(browser)[: place + 1] == entered[: place + 1]
    assert row_order(browser) == entered
    button(browser, "Submit ranking").click()
    send_when_all_answered(browser, by_key=False)
    result = waiting.join()[0]
    assert result.ranking == expected_ranking(result, entered)


def test_pairwise_equal_left_and_rlvlmf(browser, human_teacher):
    teacher = human_teacher()
    queries = [frame_query("pair-eq", 2, "pair"), frame_query("pair-left", 2, "pair"), frame_query("vlmf", 2, "rlvlmf")]
    waiting = Answering(teacher, queries)
    open_page(browser, teacher, 2)
    assert "3 of 3 queries left" in browser.find_element(By.ID, "status").text
    button(browser, "Equal").click()
    wait(browser, lambda: "pair-left" in browser.find_element(By.ID, "query").text)
    press(browser, Keys.ARROW_LEFT)
    wait(browser, lambda: "vlmf" in browser.find_element(By.ID, "query").text)
    card = browser.find_element(By.ID, "query").text
    assert "Describe what is happening in Image 1" in card and "Consider the following two" in card
    button(browser, "Right is better").click()
    send_when_all_answered(browser, by_key=False)
    equal, left, vlmf = waiting.join()
    assert equal.tie and equal.ranking == [0, 1] and equal.reason == "equal"
    assert left.ranking == left.shown_order
    assert vlmf.ranking == vlmf.shown_order[::-1]


def test_skip_undo_and_the_labels_so_far(browser, human_teacher):
    teacher = human_teacher(task="drawer-open")
    waiting = Answering(teacher, [frame_query("first", 3, task="drawer-open"), frame_query("second", 3, task="drawer-open")])
    open_page(browser, teacher, 3)
    assert teacher.prompts.description("drawer-open") in browser.find_element(By.ID, "description").text
    press(browser, "s")
    wait(browser, lambda: "second" in browser.find_element(By.ID, "query").text)
    assert "first: skip (saved, not sent yet)" in browser.find_element(By.ID, "pending").text
    press(browser, "u")
    wait(browser, lambda: "first" in browser.find_element(By.ID, "query").text)
    assert browser.find_element(By.ID, "pending").text == ""
    for key in ("2", "3", Keys.ENTER):
        press(browser, key)
    wait(browser, lambda: "second" in browser.find_element(By.ID, "query").text)
    assert "1 of 2 queries left" in browser.find_element(By.ID, "status").text
    press(browser, "s")
    send_when_all_answered(browser, by_key=True)
    first, second = waiting.join()
    assert first.ranking == expected_ranking(first, [2, 3, 1]) and not first.abstained
    assert second.abstained and second.reason == "skip"
    wait(browser, lambda: "Stored: 1 label, 1 skipped" in browser.find_element(By.ID, "totals").text)


def text_of(browser, element_id):
    return browser.find_element(By.ID, element_id).text


def test_answers_given_survive_an_interruption_and_the_resume_asks_only_the_rest(browser, human_teacher, tmp_path):
    cache = tmp_path / "teacher_cache"
    queries = [frame_query("a", 3), frame_query("b", 4), frame_query("c", 2, "pair")]  # three different cache keys
    first = human_teacher(cache_dir=cache, label_timeout_s=4.0)
    waiting = Answering(first, queries)
    open_page(browser, first, 3)
    for key in ("3", "1", Keys.ENTER):
        press(browser, key)
    wait(browser, lambda: len(tiles(browser)) == 4)
    press(browser, "s")
    wait(browser, lambda: "2 saved, not sent yet" in text_of(browser, "totals"))
    # nobody presses Send: the run is interrupted, its page goes away, the person's answers stay
    first.close()
    wait(browser, lambda: text_of(browser, "status") == "The labelling server has stopped.")
    assert text_of(browser, "query") == "The labelling session has ended. Every answer given was saved."
    assert "not sent" not in text_of(browser, "labels")

    again = human_teacher(cache_dir=cache)
    resumed = Answering(again, queries)
    open_page(browser, again, 2)
    assert "1 of 1 query left" in text_of(browser, "status")  # a and b are not asked again
    assert "2 answers from earlier, not asked again" in text_of(browser, "totals")
    press(browser, Keys.ARROW_RIGHT)
    send_when_all_answered(browser, by_key=True)
    a, b, c = resumed.join()
    assert a.cached and a.raw == "3 > 1 > 2" and b.cached and b.reason == "skip"
    assert not c.cached and c.ranking == c.shown_order[::-1]
    assert waiting.join(10)[2].reason == "timeout"


def test_backspace_moves_the_frame_back(browser, human_teacher):
    teacher = human_teacher()
    waiting = Answering(teacher, [frame_query("back", 4)])
    open_page(browser, teacher, 4)
    press(browser, "4")
    assert row_order(browser) == [4, 1, 2, 3]
    press(browser, Keys.BACKSPACE)
    assert row_order(browser) == [1, 2, 3, 4] and text_of(browser, "typed") == ""
    for key in ("2", "3", "4"):  # the last frame places itself: 2 > 3 > 4 > 1
        press(browser, key)
    assert row_order(browser) == [2, 3, 4, 1]
    press(browser, Keys.BACKSPACE)  # takes back the 4 and the 1 it placed
    assert row_order(browser) == [2, 3, 1, 4] and text_of(browser, "typed") == "typed: 2 > 3 > _ > _"
    for key in ("1", Keys.ENTER):
        press(browser, key)
    send_when_all_answered(browser, by_key=True)
    assert waiting.join()[0].raw == "2 > 3 > 1 > 4"


def test_enter_on_an_untouched_query_stores_nothing(browser, human_teacher):
    teacher = human_teacher()
    waiting = Answering(teacher, [frame_query("untouched", 4), frame_query("dragged", 3)])
    open_page(browser, teacher, 4)
    assert [t.find_element(By.CLASS_NAME, "place").text for t in tiles(browser)] == [""] * 4  # no ranking claimed
    assert not button(browser, "Submit ranking").is_enabled()
    press(browser, Keys.ENTER)
    wait(browser, lambda: "Rank the frames first" in text_of(browser, "message"))
    press(browser, "2")  # a partial order is not a ranking either
    press(browser, Keys.ENTER)
    assert teacher.session.snapshot()["pending"] == [] and "Query 1 of 2" in text_of(browser, "query")
    for key in ("1", "3", Keys.ENTER):  # the order as it started, given explicitly: 2 > 1 > 3 > 4
        press(browser, key)
    wait(browser, lambda: len(tiles(browser)) == 3)
    # a drag makes the whole row the ranking; a click is not a drag
    tiles(browser)[0].click()
    wait(browser, lambda: browser.find_element(By.ID, "zoom").is_displayed())
    press(browser, Keys.ESCAPE)
    assert not button(browser, "Submit ranking").is_enabled()
    source, target = tiles(browser)[2], tiles(browser)[0]
    ActionChains(browser).click_and_hold(source).move_to_element_with_offset(
        target, -target.size["width"] // 4, 0).release().perform()
    assert row_order(browser) == [3, 1, 2] and button(browser, "Submit ranking").is_enabled()
    press(browser, Keys.ENTER)
    send_when_all_answered(browser, by_key=True)
    assert [r.raw for r in waiting.join()] == ["2 > 1 > 3 > 4", "3 > 1 > 2"]


def test_the_page_says_when_labelling_is_done_and_what_happened(browser, human_teacher):
    teacher = human_teacher(label_timeout_s=3.0)
    waiting = Answering(teacher, [frame_query("given", 2, "pair"), frame_query("open", 2, "pair")])
    open_page(browser, teacher, 2)
    press(browser, Keys.ARROW_LEFT)
    wait(browser, lambda: "1 saved, not sent yet" in text_of(browser, "totals"))
    waiting.join(10)  # the timeout ends the batch: the answer given counts, nothing waits to be sent any more
    wait(browser, lambda: "Stored: 1 label" in text_of(browser, "totals") and "1 timed out" in text_of(browser, "totals"))
    assert "not sent" not in text_of(browser, "labels")
    teacher.finish("done: 2 labels written to out/labels.jsonl")
    wait(browser, lambda: text_of(browser, "query") == "done: 2 labels written to out/labels.jsonl")
    assert text_of(browser, "status") == "done: 2 labels written to out/labels.jsonl"
    teacher.close()  # the server stops: the last word stays on the page
    wait(browser, lambda: text_of(browser, "status") == "The labelling server has stopped.")
    assert text_of(browser, "query") == "done: 2 labels written to out/labels.jsonl"


def test_the_time_a_query_was_on_screen_and_the_labels_per_minute(browser, human_teacher):
    teacher = human_teacher()
    waiting = Answering(teacher, [frame_query("slow", 2, "pair"), frame_query("quick", 2, "pair")])
    open_page(browser, teacher, 2)
    time.sleep(1.5)
    press(browser, Keys.ARROW_LEFT)
    wait(browser, lambda: "quick" in text_of(browser, "query"))
    press(browser, "u")  # back to the first: its clock starts again
    wait(browser, lambda: "slow" in text_of(browser, "query"))
    press(browser, Keys.ARROW_RIGHT)
    wait(browser, lambda: "quick" in text_of(browser, "query"))
    time.sleep(0.5)
    press(browser, Keys.ARROW_LEFT)
    wait(browser, lambda: "labels per minute" in text_of(browser, "totals"))
    send_when_all_answered(browser, by_key=True)
    slow, quick = waiting.join()
    assert slow.latency_s < 1.0  # answered at once after the undo (it was posted over 1.5 s before)
    assert 0.4 < quick.latency_s < 3.0
    per_minute = 60 * 2 / (slow.latency_s + quick.latency_s)
    shown = float(text_of(browser, "totals").split(" labels per minute")[0].split(" · ")[-1])
    assert shown == pytest.approx(per_minute, abs=0.1)


def test_skip_and_cant_tell_are_kept_apart(browser, human_teacher, tmp_path):
    cache = tmp_path / "teacher_cache"
    queries = [frame_query("later", 3), frame_query("unsure", 2, "pair")]
    first = human_teacher(cache_dir=cache)
    waiting = Answering(first, queries)
    open_page(browser, first, 3)
    press(browser, "s")
    wait(browser, lambda: "unsure" in text_of(browser, "query"))
    button(browser, "Can't tell").click()
    send_when_all_answered(browser, by_key=True)
    later, unsure = waiting.join()
    assert (later.reason, unsure.reason) == ("skip", "cant_tell") and unsure.raw == "can't tell"
    wait(browser, lambda: "1 skipped, 1 can't tell" in text_of(browser, "totals"))

    again = human_teacher(cache_dir=cache, reask_skipped=True)  # a resume that asks the skipped ones again
    resumed = Answering(again, queries)
    open_page(browser, again, 3)
    assert "1 of 1 query left" in text_of(browser, "status")
    for key in ("3", "2", Keys.ENTER):
        press(browser, key)
    send_when_all_answered(browser, by_key=True)
    later, unsure = resumed.join()
    assert later.raw == "3 > 2 > 1" and not later.cached and unsure.cached and unsure.reason == "cant_tell"


def test_frames_fill_the_width_and_enlarge_on_click(browser, human_teacher):
    teacher = human_teacher()
    waiting = Answering(teacher, [frame_query("wide", 4), frame_query("pair", 2, "pair")])
    open_page(browser, teacher, 4)
    row = browser.find_element(By.ID, "frames")
    widths = [t.size["width"] for t in tiles(browser)]
    gaps = 3 * float(browser.execute_script("return parseFloat(getComputedStyle(arguments[0]).columnGap)", row))
    assert sum(widths) + gaps == pytest.approx(row.size["width"], rel=0.02) and min(widths) > 250
    tile = tiles(browser)[1]
    tile.click()
    zoom = browser.find_element(By.ID, "zoom-img")
    wait(browser, lambda: zoom.is_displayed() and zoom.get_attribute("src").endswith("frame=2&token=" + PageClient(teacher.url).token))
    assert zoom.size["width"] > 2 * tile.size["width"]
    press(browser, "1")  # keys do nothing while a frame is enlarged
    browser.find_element(By.ID, "zoom").click()
    wait(browser, lambda: not browser.find_element(By.ID, "zoom").is_displayed())
    assert row_order(browser) == [1, 2, 3, 4] and text_of(browser, "typed") == ""
    for key in ("4", "3", "2", Keys.ENTER):
        press(browser, key)
    wait(browser, lambda: len(tiles(browser)) == 2)
    row = browser.find_element(By.ID, "frames")
    assert all(t.size["width"] > 0.45 * row.size["width"] for t in tiles(browser))  # a pair: half the card each
    press(browser, Keys.ARROW_LEFT)
    send_when_all_answered(browser, by_key=True)
    assert [r.raw for r in waiting.join()] == ["4 > 3 > 2 > 1", "left"]


FETCH = """
const [url, options, done] = arguments;
fetch(url, options).then((res) => done(res.status), (err) => done("failed: " + err));
"""


def test_requests_from_another_site_and_malformed_ones_are_refused(browser, human_teacher):
    teacher = human_teacher()
    waiting = Answering(teacher, [frame_query("guarded", 3)])
    open_page(browser, teacher, 3)
    token = PageClient(teacher.url).token
    headers = {"X-Rankrl-Token": token, "Content-Type": "application/json"}
    bad_frame = browser.execute_async_script(FETCH, "api/image?query=guarded&frame=%C2%B2&token=" + token, {})
    deep = browser.execute_async_script(FETCH, "api/answer", {"method": "POST", "headers": headers,
                                                               "body": "[" * 30_000 + "]" * 30_000})
    assert (bad_frame, deep) == (400, 400)  # an answer each, from a server still up
    # a page of another site posts a "simple" request (text/plain, no preflight), token and all
    browser.get("data:text/html,<p>another site</p>")
    browser.execute_async_script(FETCH, f"{teacher.url.split('/?')[0]}/api/answer?token={token}", {
        "method": "POST", "mode": "no-cors", "headers": {"Content-Type": "text/plain"},
        "body": '{"query_id": "guarded", "ranking": [1, 2, 3]}'})
    assert teacher.session.snapshot()["pending"] == []  # refused: nothing was stored
    # DNS rebinding: a name of the attacker's that resolves to this machine, token and all
    rebound, profile = start_chromium("1280,1000", "--host-resolver-rules=MAP rebound.example 127.0.0.1")
    try:
        rebound.get(teacher.url.replace("127.0.0.1", "rebound.example"))
        assert "does not name this machine" in rebound.page_source
    finally:
        rebound.quit()
        shutil.rmtree(profile, ignore_errors=True)
    open_page(browser, teacher, 3)  # the page itself works as ever
    for key in ("2", "1", Keys.ENTER):
        press(browser, key)
    send_when_all_answered(browser, by_key=True)
    assert waiting.join()[0].raw == "2 > 1 > 3"
