// rankrl's labelling page: shows the open queries one at a time and posts the answers.
// No framework and no build step: the server serves this file as it is.
"use strict";

const TOKEN = new URLSearchParams(location.search).get("token") || "";
const POLL_MS = 1000;

let snapshot = null;       // the last /api/state
let fetchedAt = 0;         // when it arrived (performance.now())
let renderedKey = "";      // what the query card shows now (re-rendered only when it changes)
let busy = false;          // a POST is in flight
const orders = new Map();  // query id -> frame numbers (1..K) in the order the row shows, best first
const typed = new Map();   // query id -> frame numbers typed so far, best first
let drag = null;           // {tile, queryId, pointerId} while a frame is dragged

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
    render();
  } catch (err) {
    const status = $("status");
    status.textContent = "The labelling server is not answering (the run may have ended): " + err.message;
    status.classList.add("offline");
  }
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
  if (key !== renderedKey && !drag) {
    renderedKey = key;
    renderQueryCard(query);
  }
}

function renderStatus() {
  $("task-name").textContent = snapshot.task;
  $("description").textContent = `The goal is to ${snapshot.description}.`;
  const status = $("status");
  status.classList.remove("offline");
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
    ["timed out", "timed out", "timed out"]]) {
    if (totals[name]) parts.push(`${totals[name]} ${totals[name] === 1 ? one : many}`);
  }
  $("totals").textContent = (parts.length ? "Stored: " + parts.join(", ") : "Nothing stored yet")
    + (snapshot.pending.length ? ` · ${snapshot.pending.length} waiting to be sent` : "");
  $("pending").replaceChildren(...snapshot.pending.map((p) => el("li", {}, `${p.query_id}: ${p.entered} (not sent yet)`)));
  $("history").replaceChildren(...snapshot.history.map((h) => el("li", {}, `${h.query_id}: ${h.entered} (${h.outcome})`)));
}

function undoButton() {
  return snapshot.pending.length ? button("Undo last answer", "U", undo) : null;
}

function renderQueryCard(query) {
  const card = $("query");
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
  row.style.setProperty("--k", query.k);
  for (const frame of orderOf(query)) {
    const tile = el("div", { class: "tile", "data-frame": String(frame) },
      el("img", { src: imageUrl(query.query_id, frame), alt: `frame ${frame}`, draggable: "false" }),
      el("span", { class: "badge" }, String(frame)),
      el("span", { class: "place" }, ""));
    tile.addEventListener("pointerdown", (event) => startDrag(event, tile, query.query_id));
    row.append(tile);
  }
  const keys = query.k <= 9 ? `press the frame numbers 1\u2013${query.k} from best to worst` : "drag them";
  const nodes = [
    promptDetails(query.prompt[0]),
    el("p", { class: "hint" }, `Order the ${query.k} frames best first (left = best): drag them, or ${keys}.`),
    row,
    el("p", { class: "typed", id: "typed" }),
    el("div", { class: "buttons" },
      button("Submit ranking", "Enter", submitRanking, true),
      button("Reset order", "Esc", () => resetOrder(query)),
      button("Skip", "S", skip),
      undoButton()),
  ];
  queueMicrotask(() => markPlaces(query));
  return nodes;
}

function pairCard(query) {
  const [before, between, after] = query.analysis_first ? query.prompt : [query.prompt[0], "", ""];
  const tile = (frame, side) => el("div", { class: "tile fixed", "data-frame": String(frame) },
    el("img", { src: imageUrl(query.query_id, frame), alt: `frame ${frame} (${side})`, draggable: "false" }),
    el("span", { class: "badge" }, String(frame)),
    el("div", { class: "caption" }, `Image ${frame} (${side})`));
  const row = el("div", { class: "row", id: "frames" }, tile(1, "left"));
  row.style.setProperty("--k", 2);
  if (between) row.append(el("div", { class: "between" }, between));
  row.append(tile(2, "right"));
  const question = query.analysis_first
    ? "Which image achieves the goal better, all things considered?"
    : "Which frame achieves the goal better?";
  const buttonsRow = el("div", { class: "buttons" },
    button("Left is better", "\u2190", () => choose("left"), true),
    button("Equal", "=", () => choose("equal")),
    button("Right is better", "\u2192", () => choose("right"), true),
    button("Skip", "S", skip),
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

function markPlaces(query) {
  const row = $("frames");
  if (!row) return;
  const done = typed.get(query.query_id) || [];
  row.querySelectorAll(".tile").forEach((tile, i) => {
    tile.querySelector(".place").textContent = ordinal(i + 1);
    tile.classList.toggle("placed", done.includes(Number(tile.dataset.frame)));
  });
  const line = $("typed");
  if (line) {
    const blanks = Array(query.k - done.length).fill("_");
    line.textContent = done.length ? "typed: " + [...done, ...blanks].join(" > ") : "";
  }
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
  const next = [...sofar, frame];
  const rest = orderOf(query).filter((f) => !next.includes(f));
  if (rest.length === 1) next.push(rest[0]);  // the last frame has one place left
  typed.set(query.query_id, next);
  orders.set(query.query_id, [...next, ...orderOf(query).filter((f) => !next.includes(f))]);
  say("", "");
  showOrder(query);
}

function resetOrder(query) {
  typed.delete(query.query_id);
  orders.delete(query.query_id);
  say("", "");
  showOrder(query);
}

function startDrag(event, tile, queryId) {
  if (event.button !== 0 || busy) return;
  event.preventDefault();
  drag = { tile, queryId, pointerId: event.pointerId };
  tile.classList.add("dragging");
}

// The frame under the pointer moves to where the pointer is: before the first other frame
// that lies after the pointer (in reading order, so a wrapped row works too).
function moveDrag(event) {
  if (!drag || event.pointerId !== drag.pointerId) return;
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
  if (!drag || event.pointerId !== drag.pointerId) return;
  moveDrag(event);
  const { tile, queryId } = drag;
  tile.classList.remove("dragging");
  drag = null;
  const order = [...tile.parentElement.querySelectorAll(".tile")].map((t) => Number(t.dataset.frame));
  orders.set(queryId, order);
  typed.delete(queryId);  // the row, not the typed prefix, is the ranking now
  const query = currentQuery();
  if (query && query.query_id === queryId) markPlaces(query);
  if (snapshot) render();
}

window.addEventListener("pointermove", moveDrag);
window.addEventListener("pointerup", endDrag);
window.addEventListener("pointercancel", endDrag);

// ------------------------------------------------------------------ answers

function submitRanking() {
  const query = currentQuery();
  if (!query || !query.listwise) return;
  const ranking = orderOf(query);
  post("api/answer", { query_id: query.query_id, ranking }, () => `${query.query_id}: ${ranking.join(" > ")}`);
}

function choose(choice) {
  const query = currentQuery();
  if (!query || query.listwise) return;
  post("api/answer", { query_id: query.query_id, choice }, () => `${query.query_id}: ${choice}`);
}

function skip() {
  const query = currentQuery();
  if (!query) return;
  post("api/answer", { query_id: query.query_id, skip: true }, () => `${query.query_id}: skipped`);
}

function undo() {
  post("api/undo", undefined, (data) => {
    typed.delete(data.undone);
    return `${data.undone}: answer withdrawn`;
  });
}

function send() {
  post("api/send", undefined, (data) => `${data.sent} labels sent`);
}

document.addEventListener("keydown", (event) => {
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
  if (query.listwise) {
    if (/^[1-9]$/.test(key) && Number(key) <= query.k) typeFrame(query, Number(key));
    else if (key === "Enter") submitRanking();
    else if (key === "Escape") resetOrder(query);
    else if (key === "Backspace") {
      const sofar = typed.get(query.query_id) || [];
      typed.set(query.query_id, sofar.slice(0, Math.max(0, sofar.length - (sofar.length === query.k ? 2 : 1))));
      showOrder(query);
    } else return;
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
