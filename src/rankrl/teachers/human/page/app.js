// rankrl's labelling page: shows the open queries one at a time and posts the answers.
// No framework and no build step: the server serves this file as it is.
"use strict";

const TOKEN = new URLSearchParams(location.search).get("token") || "";
const POLL_MS = 1000;

let snapshot = null;       // the last /api/state
let fetchedAt = 0;         // when it arrived (performance.now())
let renderedKey = "";      // what the query card shows now (re-rendered only when it changes)
let busy = false;          // a POST is in flight
let serverGone = false;    // the last refresh got no answer
const orders = new Map();  // query id -> frame numbers (1..K) in the order the row shows, best first
const typed = new Map();   // query id -> frame numbers typed so far, best first
const before = new Map();  // query id -> the row's order before the first key was typed (Backspace returns to it)
const dragged = new Set(); // query ids whose row was put in order by dragging: the row is the ranking
let press = null;          // {tile, queryId, pointerId, x, y, moved} from pointerdown to pointerup
const DRAG_PX = 6;         // a press that moves less is a click: it enlarges the frame
const onScreen = { queryId: null, seconds: 0, since: null };  // how long the current query has been shown

const $ = (id) => document.getElementById(id);

function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [name, value] of Object.entries(attrs)) {
    if (name === "class") node.className = value;
    else if (name.startsWith("on")) node.addEventListener(name.slice(2), value);
    else node.setAttribute(name, value);
  }
  for (const child of children) {
    if (child !== null && child !== undefined) node.append(child);
  }
  return node;
}

function button(label, key, onClick, primary = false) {
  const attrs = { type: "button", onclick: onClick };
  if (primary) attrs.class = "primary";
  return el("button", attrs, label + " ", el("kbd", {}, key));
}

// ------------------------------------------------------------------ server calls

async function api(method, path, body) {
  const res = await fetch(path, {
    method,
    headers: { "X-Rankrl-Token": TOKEN, "Content-Type": "application/json" },
    body: body === undefined ? undefined : JSON.stringify(body),
    cache: "no-store",
  });
  let data = {};
  try { data = await res.json(); } catch (err) { /* an empty or non-JSON body */ }
  if (!res.ok) throw new Error(data.error || `the server answered ${res.status}`);
  return data;
}

function imageUrl(queryId, frame) {
  const q = new URLSearchParams({ query: queryId, frame: String(frame), token: TOKEN });
  return `api/image?${q}`;
}

async function refresh() {
  try {
    snapshot = await api("GET", "api/state");
    fetchedAt = performance.now();
    serverGone = false;
    render();
  } catch (err) {
    if (!serverGone) showGone();
    serverGone = true;
  }
}

// The server stopped (the run or `rankrl label` ended, or was interrupted): nothing shown may
// still look open or pending.  Its last word ("done: ...") stays when the page got it.
function showGone() {
  const status = $("status");
  status.classList.add("offline");
  const done = snapshot && snapshot.done;
  status.textContent = done
    ? "The labelling server has stopped."
    : "The labelling server has stopped (the run ended or was interrupted). Every answer you gave was saved.";
  $("query").replaceChildren(el("p", { class: done ? "done" : "idle" }, done || "No queries are open."));
  if (snapshot) {
    snapshot = { ...snapshot, pending: [] };  // what was given is saved; nothing waits to be sent any more
    renderLabels();
  }
  renderedKey = "gone";
  stopClock();
}

async function post(path, body, done) {
  if (busy) return;
  busy = true;
  try {
    const data = await api("POST", path, body);
    say(done(data), "info");
  } catch (err) {
    say(err.message, "error");
  } finally {
    busy = false;
    await refresh();
  }
}

function say(text, kind) {
  const box = $("message");
  box.textContent = text || "";
  box.className = "message " + (kind || "");
}

// ------------------------------------------------------------------ what is shown

function currentQuery() {
  if (!snapshot || snapshot.state !== "open") return null;
  return snapshot.queries.find((q) => q.entered === null) || null;
}

function orderOf(query) {
  if (!orders.has(query.query_id)) {
    orders.set(query.query_id, Array.from({ length: query.k }, (_, i) => i + 1));
  }
  return orders.get(query.query_id);
}

function render() {
  renderStatus();
  renderLabels();
  const query = currentQuery();
  const key = [snapshot.batch, snapshot.state, query ? query.query_id : "-", snapshot.pending.length].join("|");
  if (key !== renderedKey && !press) {
    renderedKey = key;
    renderQueryCard(query);
    startClock(query);
  }
}

// ------------------------------------------------------------------ time on screen

function startClock(query) {
  const id = query ? query.query_id : null;
  if (id === onScreen.queryId) return;
  onScreen.queryId = id;
  onScreen.seconds = 0;
  onScreen.since = id !== null && document.visibilityState === "visible" ? performance.now() : null;
}

function stopClock() {
  if (onScreen.since !== null) onScreen.seconds += (performance.now() - onScreen.since) / 1000;
  onScreen.since = null;
}

function secondsOnScreen() {
  const running = onScreen.since === null ? 0 : (performance.now() - onScreen.since) / 1000;
  return Math.round((onScreen.seconds + running) * 1000) / 1000;
}

document.addEventListener("visibilitychange", () => {
  if (document.visibilityState === "visible") {
    if (onScreen.queryId !== null && onScreen.since === null) onScreen.since = performance.now();
  } else {
    stopClock();
  }
});

function renderStatus() {
  $("task-name").textContent = snapshot.task;
  $("description").textContent = `The goal is to ${snapshot.description}.`;
  const status = $("status");
  status.classList.remove("offline");
  if (snapshot.state === "done") {
    status.textContent = snapshot.done;
    return;
  }
  if (snapshot.state === "idle") {
    status.textContent = "No queries open: the training loop posts them here when it needs labels.";
    return;
  }
  const total = snapshot.queries.length;
  let text = snapshot.state === "sent"
    ? "Labels sent: training goes on."
    : `${snapshot.left} of ${total} ${total === 1 ? "query" : "queries"} left in this iteration`;
  if (snapshot.seconds_left !== null && snapshot.state === "open") {
    const left = Math.max(0, snapshot.seconds_left - (performance.now() - fetchedAt) / 1000);
    const minutes = Math.floor(left / 60);
    const seconds = String(Math.floor(left % 60)).padStart(2, "0");
    text += ` · timeout in ${minutes}:${seconds}`;
  }
  status.textContent = text;
}

function renderLabels() {
  const totals = snapshot.totals;
  const parts = [];
  for (const [name, one, many] of [["label", "label", "labels"], ["tie", "tie", "ties"],
    ["no preference", "no preference", "no preference"], ["skipped", "skipped", "skipped"],
    ["can't tell", "can't tell", "can't tell"], ["timed out", "timed out", "timed out"]]) {
    if (totals[name]) parts.push(`${totals[name]} ${totals[name] === 1 ? one : many}`);
  }
  const extra = [];
  if (snapshot.pending.length) extra.push(`${snapshot.pending.length} saved, not sent yet`);
  if (snapshot.per_minute !== null) extra.push(`${snapshot.per_minute.toFixed(1)} labels per minute`);
  if (snapshot.earlier) {
    extra.push(`${snapshot.earlier} ${snapshot.earlier === 1 ? "answer" : "answers"} from earlier, not asked again`);
  }
  $("totals").textContent = (parts.length ? "Stored: " + parts.join(", ") : "Nothing stored yet")
    + extra.map((text) => " · " + text).join("");
  $("pending").replaceChildren(...snapshot.pending.map((p) => el("li", {}, `${p.query_id}: ${p.entered} (saved, not sent yet)`)));
  $("history").replaceChildren(...snapshot.history.map((h) => el("li", {}, `${h.query_id}: ${h.entered} (${h.outcome})`)));
}

function undoButton() {
  return snapshot.pending.length ? button("Undo last answer", "U", undo) : null;
}

function renderQueryCard(query) {
  const card = $("query");
  if (snapshot && snapshot.state === "done") {
    card.replaceChildren(el("p", { class: "done" }, snapshot.done));
    return;
  }
  if (!snapshot || snapshot.state === "idle") {
    card.replaceChildren(el("p", { class: "idle" }, "Waiting for the next queries\u2026"));
    return;
  }
  if (snapshot.state === "sent") {
    card.replaceChildren(el("p", { class: "idle" }, "Labels sent. The next queries will appear here."));
    return;
  }
  if (query === null) {
    card.replaceChildren(
      el("h2", {}, `All ${snapshot.queries.length} queries answered`),
      el("p", { class: "hint" }, "Send the labels to the training loop, or undo the last answer first."),
      el("div", { class: "buttons" }, button("Send labels", "Enter", send, true), undoButton()),
    );
    return;
  }
  const index = snapshot.queries.indexOf(query) + 1;
  const head = el("h2", {}, `Query ${index} of ${snapshot.queries.length} `, el("code", {}, query.query_id));
  if (query.listwise) card.replaceChildren(head, ...rankCard(query));
  else card.replaceChildren(head, ...pairCard(query));
}

function rankCard(query) {
  const row = el("div", { class: "row", id: "frames" });
  for (const frame of orderOf(query)) {
    const tile = el("div", { class: "tile", "data-frame": String(frame) },
      el("img", { src: imageUrl(query.query_id, frame), alt: `frame ${frame}`, draggable: "false" }),
      el("span", { class: "badge" }, String(frame)),
      el("span", { class: "place" }, ""));
    tile.addEventListener("pointerdown", (event) => startPress(event, tile, query.query_id));
    row.append(tile);
  }
  const keys = query.k <= 9 ? `press the frame numbers 1\u2013${query.k} from best to worst` : "drag them";
  const submit = button("Submit ranking", "Enter", submitRanking, true);
  submit.id = "submit";
  const nodes = [
    promptDetails(query.prompt[0]),
    el("p", { class: "hint" }, `Order the ${query.k} frames best first (left = best): drag them, or ${keys}. `
      + "Click a frame to enlarge it."),
    row,
    el("p", { class: "typed", id: "typed" }),
    el("div", { class: "buttons" },
      submit,
      button("Reset order", "Esc", () => resetOrder(query)),
      ...abstainButtons(),
      undoButton()),
  ];
  queueMicrotask(() => markPlaces(query));
  return nodes;
}

// Skip: not now (a resume can ask it again). Can't tell: looked, and the frames cannot be ordered.
function abstainButtons() {
  return [button("Skip", "S", skip), button("Can't tell", "C", cantTell)];
}

function pairCard(query) {
  const [before, between, after] = query.analysis_first ? query.prompt : [query.prompt[0], "", ""];
  const tile = (frame, side) => {
    const node = el("div", { class: "tile fixed", "data-frame": String(frame) },
      el("img", { src: imageUrl(query.query_id, frame), alt: `frame ${frame} (${side})`, draggable: "false" }),
      el("span", { class: "badge" }, String(frame)),
      el("div", { class: "caption" }, `Image ${frame} (${side})`));
    node.addEventListener("click", () => enlarge(node));
    return node;
  };
  const row = el("div", { class: "row", id: "frames" }, tile(1, "left"));
  if (between) row.append(el("div", { class: "between" }, between));
  row.append(tile(2, "right"));
  const question = query.analysis_first
    ? "Which image achieves the goal better, all things considered?"
    : "Which frame achieves the goal better?";
  const buttonsRow = el("div", { class: "buttons" },
    button("Left is better", "\u2190", () => choose("left"), true),
    button("Equal", "=", () => choose("equal")),
    button("Right is better", "\u2192", () => choose("right"), true),
    ...abstainButtons(),
    undoButton());
  if (!query.analysis_first) {
    return [promptDetails(before), row, el("p", { class: "hint" }, question), buttonsRow];
  }
  return [
    el("p", { class: "prompt" }, before),
    row,
    after ? el("p", { class: "prompt" }, after) : null,
    el("p", { class: "hint" }, question),
    buttonsRow,
  ].filter((node) => node !== null);
}

function promptDetails(text) {
  return el("details", { class: "prompt" }, el("summary", {}, "The prompt a VLM gets"), text);
}

// Only an order the person gave counts: every frame typed, or the row dragged into order.  The
// places are shown for the frames placed so far, so an untouched row claims no ranking.
function isOrdered(query) {
  return dragged.has(query.query_id) || (typed.get(query.query_id) || []).length === query.k;
}

function markPlaces(query) {
  const row = $("frames");
  if (!row) return;
  const done = typed.get(query.query_id) || [];
  const all = dragged.has(query.query_id);
  row.querySelectorAll(".tile").forEach((tile, i) => {
    const placed = all || done.includes(Number(tile.dataset.frame));
    tile.querySelector(".place").textContent = placed ? ordinal(i + 1) : "";
    tile.classList.toggle("placed", placed);
  });
  const line = $("typed");
  if (line) {
    const blanks = Array(query.k - done.length).fill("_");
    line.textContent = done.length ? "typed: " + [...done, ...blanks].join(" > ") : "";
  }
  const submit = $("submit");
  if (submit) submit.disabled = !isOrdered(query);
}

function ordinal(n) {
  return n === 1 ? "best" : n === 2 ? "2nd" : n === 3 ? "3rd" : `${n}th`;
}

function showOrder(query) {
  const row = $("frames");
  const tiles = new Map([...row.querySelectorAll(".tile")].map((t) => [Number(t.dataset.frame), t]));
  for (const frame of orderOf(query)) row.append(tiles.get(frame));
  markPlaces(query);
}

// ------------------------------------------------------------------ ranking by keyboard and by drag

function typeFrame(query, frame) {
  const sofar = typed.get(query.query_id) || [];
  if (sofar.length === query.k) {
    say("All frames are placed: Enter submits, Esc starts over.", "info");
    return;
  }
  if (sofar.includes(frame)) {
    say(`Frame ${frame} is already placed (${ordinal(sofar.indexOf(frame) + 1)}).`, "error");
    return;
  }
  if (!sofar.length) before.set(query.query_id, [...orderOf(query)]);
  const next = [...sofar, frame];
  const rest = orderOf(query).filter((f) => !next.includes(f));
  if (rest.length === 1) next.push(rest[0]);  // the last frame has one place left
  setTyped(query, next);
  say("", "");
}

// The row shows the typed frames first, then the others in the order they had before typing began.
function setTyped(query, frames) {
  const id = query.query_id;
  const base = before.get(id) || orderOf(query);
  typed.set(id, frames);
  orders.set(id, [...frames, ...base.filter((f) => !frames.includes(f))]);
  if (!frames.length) before.delete(id);
  showOrder(query);
}

function untype(query) {
  const sofar = typed.get(query.query_id) || [];
  if (!sofar.length) return;
  // the last frame placed itself: Backspace takes back the key typed before it too
  setTyped(query, sofar.slice(0, Math.max(0, sofar.length - (sofar.length === query.k ? 2 : 1))));
}

function resetOrder(query) {
  typed.delete(query.query_id);
  orders.delete(query.query_id);
  before.delete(query.query_id);
  dragged.delete(query.query_id);
  say("", "");
  showOrder(query);
}

function startPress(event, tile, queryId) {
  if (event.button !== 0 || busy) return;
  event.preventDefault();
  press = { tile, queryId, pointerId: event.pointerId, x: event.clientX, y: event.clientY, moved: false };
}

// The frame under the pointer moves to where the pointer is: before the first other frame
// that lies after the pointer (in reading order, so a wrapped row works too).
function moveDrag(event) {
  if (!press || event.pointerId !== press.pointerId) return;
  if (!press.moved) {
    if (Math.hypot(event.clientX - press.x, event.clientY - press.y) < DRAG_PX) return;
    press.moved = true;
    press.tile.classList.add("dragging");
  }
  const drag = press;
  const row = drag.tile.parentElement;
  const others = [...row.querySelectorAll(".tile")].filter((t) => t !== drag.tile);
  const after = others.find((t) => {
    const r = t.getBoundingClientRect();
    return event.clientY < r.top || (event.clientY <= r.bottom && event.clientX < r.left + r.width / 2);
  });
  const ref = after || null;
  if (drag.tile.nextElementSibling !== ref || (ref === null && row.lastElementChild !== drag.tile)) {
    row.insertBefore(drag.tile, ref);
  }
}

function endDrag(event) {
  if (!press || event.pointerId !== press.pointerId) return;
  moveDrag(event);
  const { tile, queryId, moved } = press;
  tile.classList.remove("dragging");
  press = null;
  if (!moved) {
    if (event.type === "pointerup") enlarge(tile);
    return;
  }
  const order = [...tile.parentElement.querySelectorAll(".tile")].map((t) => Number(t.dataset.frame));
  orders.set(queryId, order);
  typed.delete(queryId);  // the row, not the typed prefix, is the ranking now
  before.delete(queryId);
  dragged.add(queryId);
  say("", "");
  const query = currentQuery();
  if (query && query.query_id === queryId) markPlaces(query);
  if (snapshot) render();
}

// ------------------------------------------------------------------ a frame, enlarged

function enlarge(tile) {
  const img = tile.querySelector("img");
  $("zoom-img").src = img.src;
  $("zoom-img").alt = img.alt + ", enlarged";
  $("zoom-caption").textContent = `Frame ${tile.dataset.frame}: click or press Esc to close`;
  $("zoom").hidden = false;
}

function closeZoom() {
  $("zoom").hidden = true;
}

$("zoom").addEventListener("click", closeZoom);

window.addEventListener("pointermove", moveDrag);
window.addEventListener("pointerup", endDrag);
window.addEventListener("pointercancel", endDrag);

// ------------------------------------------------------------------ answers

function submitRanking() {
  const query = currentQuery();
  if (!query || !query.listwise) return;
  if (!isOrdered(query)) {
    say(`Rank the frames first: press all ${query.k} frame numbers from best to worst, or drag them into `
      + "order. The order they start in is not a ranking.", "error");
    return;
  }
  const ranking = orderOf(query);
  answer(query, { ranking }, `${ranking.join(" > ")}`);
}

function answer(query, fields, said) {
  const body = { query_id: query.query_id, ...fields, seconds: secondsOnScreen() };
  post("api/answer", body, () => `${query.query_id}: ${said}`);
}

function choose(choice) {
  const query = currentQuery();
  if (!query || query.listwise) return;
  answer(query, { choice }, choice);
}

function skip() {
  const query = currentQuery();
  if (query) answer(query, { skip: true }, "skipped");
}

function cantTell() {
  const query = currentQuery();
  if (query) answer(query, { cant_tell: true }, "can't tell");
}

function undo() {
  post("api/undo", undefined, (data) => {
    typed.delete(data.undone);
    before.delete(data.undone);
    dragged.delete(data.undone);
    orders.delete(data.undone);
    return `${data.undone}: answer withdrawn`;
  });
}

function send() {
  post("api/send", undefined, (data) => `${data.sent} labels sent`);
}

document.addEventListener("keydown", (event) => {
  if (!$("zoom").hidden) {
    if (event.key === "Escape" || event.key === "Enter" || event.key === " ") closeZoom();
    event.preventDefault();  // nothing is answered while a frame is enlarged
    return;
  }
  if (!snapshot || busy || event.ctrlKey || event.metaKey || event.altKey) return;
  const query = currentQuery();
  const key = event.key;
  if (key === "u" || key === "U") { undo(); event.preventDefault(); return; }
  if (snapshot.state === "open" && query === null) {
    if (key === "Enter") { send(); event.preventDefault(); }
    return;
  }
  if (query === null) return;
  if (key === "s" || key === "S") { skip(); event.preventDefault(); return; }
  if (key === "c" || key === "C") { cantTell(); event.preventDefault(); return; }
  if (query.listwise) {
    if (/^[1-9]$/.test(key) && Number(key) <= query.k) typeFrame(query, Number(key));
    else if (key === "Enter") submitRanking();
    else if (key === "Escape") resetOrder(query);
    else if (key === "Backspace") untype(query);
    else return;
  } else {
    if (key === "ArrowLeft" || key === "1") choose("left");
    else if (key === "ArrowRight" || key === "2") choose("right");
    else if (key === "=" || key === "e" || key === "E") choose("equal");
    else return;
  }
  event.preventDefault();
});

refresh();
setInterval(refresh, POLL_MS);
