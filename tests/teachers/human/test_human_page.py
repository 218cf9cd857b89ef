"""The labelling page in a real headless Chromium (Selenium + Debian's chromedriver).

Each test ranks or compares frames the way a person would (keys, drags, buttons)
and checks the ranking the teacher returns against the order entered.
"""

import pytest
from selenium.common.exceptions import StaleElementReferenceException
from selenium.webdriver.common.action_chains import ActionChains
from selenium.webdriver.common.by import By
from selenium.webdriver.common.keys import Keys
from selenium.webdriver.support.ui import WebDriverWait

from human_helpers import Answering, frame_query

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
    found = browser.find_elements(By.XPATH, f"//button[starts-with(normalize-space(.), '{label}')]")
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
    assert "first: skip (not sent yet)" in browser.find_element(By.ID, "pending").text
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
