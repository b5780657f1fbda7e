// The page of plan-kg serve: plain JavaScript and SVG, no library, nothing fetched from elsewhere.
// It asks /v1/plan/stream for a plan and draws each event as the planner makes it: the subgraph (seeds, kept
// edges and their adapted weights, the hints they became), each step with the candidates it beat, the
// consensus, and with the simulator box ticked each step's verdict (/v1/execute). A composite task ("A and B")
// is planned part by part: each part's subgraph is added to the drawing, its steps under its own heading.
"use strict";

const SVG = "http://www.w3.org/2000/svg";
const GRAVITY = 0.02, MAX_ZOOM = 6, LABEL_ROOM = 110, LABELS_UP_TO = 60; // the layout's pull to the centre; pixels for labels
const TOKEN_KEY = "plan-kg-token";
const $ = (id) => document.getElementById(id);
let running = null; // the AbortController of the plan being streamed
let lastTask = null; // the task whose graph is drawn
let lastDomain = null;
let lastGraph = null;

// A token comes in the address's fragment (#token=...), which the browser never sends to the server, so it is
// in no log; it is kept for this tab only and taken out of the address bar.
(function takeToken() {
  const match = location.hash.match(/token=([^&]+)/);
  if (match) {
    sessionStorage.setItem(TOKEN_KEY, decodeURIComponent(match[1]));
    history.replaceState(null, "", location.pathname);
  }
})();

function headers(json) {
  const result = {Accept: "application/json"};
  if (json) result["Content-Type"] = "application/json";
  const token = sessionStorage.getItem(TOKEN_KEY);
  if (token) result.Authorization = "Bearer " + token;
  return result;
}

function status(text, error) {
  $("status").textContent = text;
  $("status").classList.toggle("error", Boolean(error));
}

async function problem(response) {
  // The server's one-line message, and when to come back where it says so.
  let message = response.statusText;
  try { message = (await response.json()).error || message; } catch (ignored) { /* not JSON */ }
  if (response.status === 401) $("token-form").hidden = false;
  const wait = response.headers.get("Retry-After");
  return `${response.status}: ${message}${wait ? ` (try again in ${wait} s)` : ""}`;
}

async function start() {
  const response = await fetch("/v1/health", {headers: headers(false)});
  if (!response.ok) { status(await problem(response), true); return; }
  const health = await response.json();
  const select = $("domain");
  select.replaceChildren(...health.domains.map((name) => new Option(name, name, false, name === health.domain)));
  $("max-steps").value = health.settings.max_steps;
  $("max-steps").max = health.limits.settings.max_steps;
  $("task").maxLength = health.limits.task_chars;
  status(`Ready: ${health.backend} ${health.model || ""}, ${health.pool.workers} worker(s). Type a task.`);
}

// Server-sent events over fetch (EventSource cannot POST, nor send a token).
async function* events(response) {
  const reader = response.body.getReader();
  const decoder = new TextDecoder();
  let buffer = "";
  for (;;) {
    const {value, done} = await reader.read();
    if (done) return;
    buffer += decoder.decode(value, {stream: true});
    let end;
    while ((end = buffer.indexOf("\n\n")) >= 0) {
      const block = buffer.slice(0, end);
      buffer = buffer.slice(end + 2);
      let name = "message";
      const data = [];
      for (const line of block.split("\n")) {
        if (line.startsWith("event: ")) name = line.slice(7);
        else if (line.startsWith("data: ")) data.push(line.slice(6));
      }
      if (data.length) yield [name, JSON.parse(data.join("\n"))];
    }
  }
}

async function plan(event) {
  event.preventDefault();
  if (running) running.abort(); // the server frees the earlier request's place
  running = new AbortController();
  const task = $("task").value;
  const body = {task, domain: $("domain").value || null, settings: {}};
  const most = parseInt($("max-steps").value, 10);
  if (most > 0) body.settings.max_steps = most;
  clear();
  lastTask = task;
  lastDomain = body.domain;
  const began = performance.now();
  const clock = setInterval(() => {
    if ($("status").dataset.phase === "planning") {
      status(`Planning ... ${((performance.now() - began) / 1000).toFixed(1)} s`);
    }
  }, 200);
  status("Sending ...");
  try {
    const response = await fetch("/v1/plan/stream", {method: "POST", headers: headers(true),
                                                      body: JSON.stringify(body), signal: running.signal});
    if (!response.ok) { status(await problem(response), true); return; }
    for await (const [name, data] of events(response)) {
      if (name === "queued") { $("status").dataset.phase = "queued"; status(`Waiting for a planner: ${data.position} ahead`); }
      else if (name === "started") { $("status").dataset.phase = "planning"; }
      else if (name === "subgraph") showSubgraph(data);
      else if (name === "step") showStep(data);
      else if (name === "consensus") showConsensus(data);
      else if (name === "plan") {
        $("status").dataset.phase = "done";
        status(`Planned in ${((performance.now() - began) / 1000).toFixed(1)} s.`);
        await showPlan(data);
      } else if (name === "error") { $("status").dataset.phase = "done"; status(`${data.status}: ${data.error}`, true); }
    }
  } catch (error) {
    if (error.name !== "AbortError") status(`The server went away: ${error.message}`, true);
  } finally {
    clearInterval(clock);
  }
}

function clear() {
  $("steps").replaceChildren();
  $("plan").replaceChildren();
  $("chosen").hidden = true;
  $("consensus").hidden = true;
  $("timings").textContent = "";
  $("plan-summary").textContent = "";
  $("graph-summary").textContent = "";
  $("all-edges").disabled = true;
  drawGraph({edges: [], seeds: [], links: [], hints: []});
}

function element(tag, className, text) {
  const node = document.createElement(tag);
  if (className) node.className = className;
  if (text !== undefined) node.textContent = text;
  return node;
}

function partHeading(number, task) { return element("li", "part", `Part ${number}: ${task}`); }

function showSubgraph(data) {
  const hints = data.admissible_prompt.slice();
  if (data.part > 0 && lastGraph) { // the next part of a composite task: added to the drawing
    if (data.part === 1) $("steps").prepend(partHeading(1, lastGraph.task));
    $("steps").append(partHeading(data.part + 1, data.task));
    lastGraph = {edges: lastGraph.edges.concat(data.edges), seeds: [...new Set(lastGraph.seeds.concat(data.seeds))],
                 links: lastGraph.links.concat(data.links), hints: [...new Set(lastGraph.hints.concat(hints))],
                 room: lastGraph.room || data.room, hops: data.hops, task: lastGraph.task,
                 retrieved: lastGraph.retrieved + data.subgraph_edges};
  } else {
    lastGraph = {edges: data.edges, seeds: data.seeds, links: data.links, hints, room: data.room, hops: data.hops,
                 task: data.task, retrieved: data.subgraph_edges};
  }
  const took = drawGraph(lastGraph);
  $("graph-summary").textContent = `${lastGraph.edges.length} of ${lastGraph.retrieved} retrieved edges kept, ` +
    `${lastGraph.hints.length} hints` + (lastGraph.room ? `, room: ${lastGraph.room}` : "") +
    ` (drawn in ${took.toFixed(0)} ms)`;
  $("all-edges").disabled = false;
}

function fixed(value) { return value === null || value === undefined ? "" : Number(value).toFixed(2); }

function showStep(data) {
  if (!data.step) return; // the record of why the plan stopped: shown with the plan
  const item = element("li");
  item.value = data.number; // numbered within its part
  const line = element("div", "step");
  line.append(element("span", "text", data.step));
  const first = data.candidates.find((c) => c.step === data.step) || data.candidates[0];
  if (first && first.source) line.append(element("span", `badge ${first.source}`, first.source));
  line.append(element("span", "score", fixed(data.score)));
  if (data.generated) line.append(element("span", "score", `wrote: "${data.generated}"`));
  item.append(line);
  const others = data.candidates.filter((c) => c.step !== data.step);
  const details = element("details");
  details.append(element("summary", null, `${others.length} candidates it beat`));
  const table = element("table");
  const head = element("tr");
  for (const name of ["candidate", "score", "source", "log-prob", "repeat", "hint bonus"]) head.append(element("th", null, name));
  table.append(head);
  for (const c of data.candidates) {
    const row = element("tr", c.step === data.step ? "won" : "");
    row.append(element("td", null, c.step), element("td", "num", fixed(c.score)),
               element("td", null, c.source || ""), element("td", "num", fixed(c.logprob ?? c.first_word)),
               element("td", "num", fixed(c.repeat)), element("td", "num", fixed(c.bonus)));
    table.append(row);
  }
  details.append(table);
  item.append(details);
  $("steps").append(item);
  $("plan-summary").textContent = `${$("steps").querySelectorAll("li:not(.part)").length} chosen so far`;
}

function showConsensus(data) {
  $("consensus").hidden = false;
  const voters = data.voters.length ? data.voters.join(", ") : "none";
  $("consensus-note").textContent = "The plan is the candidate agreeing most (mean ROUGE-1) with the others and " +
    `the voters (${voters}): ${data.chosen === "model" ? "the model's" : `the program of "${data.chosen}"`}.`;
  const body = $("consensus").querySelector("tbody");
  body.replaceChildren();
  const best = Math.max(...data.agreement, 1e-9);
  data.candidates.forEach((name, i) => {
    const row = element("tr", (name === data.chosen) ? "won" : "");
    const bar = element("span", "bar");
    bar.style.width = `${Math.round(120 * data.agreement[i] / best)}px`;
    const cell = element("td", "num", `${data.agreement[i].toFixed(2)} `);
    cell.append(bar);
    row.append(element("td", null, name === "model" ? "the model's steps" : name), cell);
    body.append(row);
  });
}

async function showPlan(data) {
  const trace = data.trace;
  $("plan-summary").textContent = `${data.steps.length} steps, stopped: ${trace.stop_reason}`;
  $("timings").textContent = "Seconds: " + Object.entries(data.timings).map(([k, v]) => `${k} ${v.toFixed(2)}`).join(", ");
  const chosen = trace.consensus ? trace.consensus.chosen : "model";
  $("chosen").hidden = false;
  $("chosen-note").textContent = chosen === "model" ? "The consensus kept the model's steps." :
    `The consensus chose the program of "${chosen}" over the model's steps.`;
  const list = $("plan");
  list.replaceChildren(...data.steps.map((step) => {
    const item = element("li");
    const line = element("div", "step");
    line.append(element("span", "text", step));
    item.append(line);
    return item;
  }));
  if (trace.execution) { // planned with the simulator (execute setting): its verdicts are in the trace
    trace.execution.forEach((record, i) => { if (list.children[i]) verdict(list.children[i], record.status, record.reason); });
  } else if ($("execute").checked && data.steps.length) {
    await execute(data.steps, list);
  }
}

function verdict(item, outcome, reason) {
  const ok = outcome === "executed";
  item.querySelector(".step").append(element("span", `badge ${ok ? "ok" : "failed"}`,
                                             ok ? "ran" : `${outcome}${reason ? ": " + reason : ""}`));
}

async function execute(steps, list) {
  const response = await fetch("/v1/execute", {method: "POST", headers: headers(true), body: JSON.stringify({steps})});
  if (!response.ok) { $("chosen-note").textContent += ` Simulator: ${await problem(response)}`; return; }
  const result = await response.json();
  result.steps.forEach((record, i) => { if (list.children[i]) verdict(list.children[i], record.status, record.reason); });
  $("chosen-note").textContent += ` In ${result.scene}: ${result.executable ? "executable" : "not executable"}, ` +
    `${result.steps.filter((s) => s.status === "executed").length} of ${result.steps.length} steps ran.`;
}

async function allEdges() {
  if (!lastTask || !lastGraph) return;
  // As the planner retrieves them (50 edges a hop), before adaption kept the best.
  const body = {task: lastTask, domain: lastDomain, settings: lastGraph.hops ? {hops: lastGraph.hops} : {}};
  const response = await fetch("/v1/subgraph", {method: "POST", headers: headers(true), body: JSON.stringify(body)});
  if (!response.ok) { status(await problem(response), true); return; }
  const data = await response.json();
  const key = (e) => `${e.head}|${e.relation}|${e.tail}`;
  const kept = new Map(lastGraph.edges.map((e, i) => [key(e), i]));
  const edges = lastGraph.edges.slice(), links = lastGraph.links.slice();
  for (const e of data.edges) {
    if (!kept.has(key(e))) { edges.push({...e, adapted: null}); links.push({hints: [], sentences: []}); }
  }
  const took = drawGraph({edges, seeds: lastGraph.seeds, links, hints: lastGraph.hints, room: lastGraph.room});
  $("graph-summary").textContent = `every retrieved edge: ${edges.length}, ${kept.size} kept, in blue ` +
    `(drawn in ${took.toFixed(0)} ms)`;
}

// The drawing: a force-directed layout of the concepts (a fixed number of rounds from a fixed start, so the
// same graph is drawn the same way), the hints in a column on the right, a dashed line from each edge to the
// hints it became. Returns the milliseconds it took.
function drawGraph(graph) {
  const began = performance.now();
  const svg = $("graph");
  svg.replaceChildren();
  const width = 1000, height = 640, right = graph.hints.length ? 700 : 980;
  if (!graph.edges.length) {
    const text = document.createElementNS(SVG, "text");
    text.setAttribute("x", 20); text.setAttribute("y", 40); text.setAttribute("class", "empty");
    text.textContent = lastTask ? "No edges: the task names no known concept." : "The subgraph of a task appears here.";
    svg.append(text);
    return performance.now() - began;
  }
  const seeds = new Set(graph.seeds);
  const names = [...new Set(graph.edges.flatMap((e) => [e.head, e.tail]))];
  const index = new Map(names.map((n, i) => [n, i]));
  const count = names.length;
  const hop = new Float64Array(count);
  for (const e of graph.edges) hop[index.get(e.tail)] = Math.max(hop[index.get(e.tail)], e.hop);
  const x = new Float64Array(count), y = new Float64Array(count);
  names.forEach((name, i) => {
    const angle = 2 * Math.PI * i / count;
    const radius = seeds.has(name) ? 30 : 80 + 90 * hop[i];
    x[i] = Math.cos(angle) * radius;
    y[i] = Math.sin(angle) * radius;
  });
  const pairs = graph.edges.map((e) => [index.get(e.head), index.get(e.tail)]);
  const k = Math.sqrt((right * height) / Math.max(count, 1)) * 0.6;
  const dx = new Float64Array(count), dy = new Float64Array(count), reach = 9 * k * k;
  let heat = 60;
  for (let round = 0; round < 300; round++) {
    dx.fill(0); dy.fill(0);
    for (let i = 0; i < count; i++) {
      for (let j = i + 1; j < count; j++) {
        const ex = x[i] - x[j], ey = y[i] - y[j];
        const d2 = ex * ex + ey * ey + 0.01;
        if (d2 > reach) continue; // far nodes do not push: unjoined parts stay near, held by the gravity
        const push = (k * k) / d2;
        dx[i] += ex * push; dy[i] += ey * push; dx[j] -= ex * push; dy[j] -= ey * push;
      }
    }
    for (const [a, b] of pairs) {
      const ex = x[a] - x[b], ey = y[a] - y[b];
      const d = Math.sqrt(ex * ex + ey * ey) + 0.01;
      const pull = d / k;
      dx[a] -= ex * pull; dy[a] -= ey * pull; dx[b] += ex * pull; dy[b] += ey * pull;
    }
    for (let i = 0; i < count; i++) {
      dx[i] -= x[i] * GRAVITY; // keeps the parts of a graph that no edge joins (two seeds) near each other
      dy[i] -= y[i] * GRAVITY;
      const d = Math.sqrt(dx[i] * dx[i] + dy[i] * dy[i]) + 0.01;
      const step = Math.min(d, heat);
      x[i] += dx[i] / d * step;
      y[i] += dy[i] / d * step;
    }
    heat = Math.max(1, heat * 0.985);
  }
  // One scale for both axes (a circle stays a circle), at most MAX_ZOOM: a small graph is drawn small, centred.
  const box = (values) => [Math.min(...values), Math.max(...values)];
  const [x0, x1] = box(x), [y0, y1] = box(y);
  const areaWidth = right - 40 - LABEL_ROOM, areaHeight = height - 60;
  const scale = Math.min(areaWidth / (x1 - x0 || 1), areaHeight / (y1 - y0 || 1), MAX_ZOOM);
  const left = 40 + (areaWidth - (x1 - x0) * scale) / 2, upper = 30 + (areaHeight - (y1 - y0) * scale) / 2;
  const px = Array.from(x, (v) => left + (v - x0) * scale), py = Array.from(y, (v) => upper + (v - y0) * scale);

  const layer = (name) => { const g = document.createElementNS(SVG, "g"); g.setAttribute("class", name); svg.append(g); return g; };
  const edgesLayer = layer("edges"), linksLayer = layer("links"), nodesLayer = layer("nodes"), hintsLayer = layer("hints");
  const shape = (tag, attributes, parent) => {
    const node = document.createElementNS(SVG, tag);
    for (const [key, value] of Object.entries(attributes)) node.setAttribute(key, value);
    parent.append(node);
    return node;
  };
  const title = (node, text) => { shape("title", {}, node).textContent = text; };

  // The hints: in the column, each as near as the column allows to the mean height of the edges it came from.
  const hintY = new Map();
  const hints = graph.hints;
  const wanted = hints.map((hint) => {
    const from = graph.edges.map((e, i) => ((graph.links[i] || {hints: []}).hints.includes(hint) ?
      (py[index.get(e.head)] + py[index.get(e.tail)]) / 2 : null)).filter((v) => v !== null);
    return [hint, from.length ? from.reduce((a, b) => a + b, 0) / from.length : height / 2];
  }).sort((a, b) => a[1] - b[1]);
  const gap = Math.min(34, (height - 40) / Math.max(hints.length, 1));
  const top = Math.max(20, Math.min(wanted.length ? wanted[0][1] : 20, height - 20 - gap * hints.length));
  wanted.forEach(([hint], i) => hintY.set(hint, top + i * gap));
  const hintNodes = new Map();
  for (const hint of hints) {
    const g = shape("g", {class: "hint", transform: `translate(${right + 20},${hintY.get(hint)})`}, hintsLayer);
    shape("rect", {x: 0, y: -11, width: width - right - 30, height: 22}, g);
    const text = shape("text", {x: 6, y: 4}, g);
    text.textContent = hint.length > 38 ? hint.slice(0, 37) + "..." : hint;
    title(g, `hint: ${hint}` + (hint === `walk to ${graph.room}` ? " (the room the graph places the task in)" : ""));
    hintNodes.set(hint, g);
  }

  const lit = (nodes, on) => nodes.forEach((node) => node.classList.toggle("lit", on));
  const byHint = new Map(hints.map((h) => [h, []]));
  graph.edges.forEach((e, i) => {
    const a = index.get(e.head), b = index.get(e.tail);
    const kept = e.adapted !== null && e.adapted !== undefined;
    const weight = kept ? e.adapted : e.weight / 2;
    const line = shape("line", {x1: px[a], y1: py[a], x2: px[b], y2: py[b], class: `edge${kept ? " kept" : ""}`,
                                "stroke-width": (0.6 + 4 * Math.max(0, weight)).toFixed(2), "marker-end": "url(#arrow)"},
                       edgesLayer);
    const link = graph.links[i] || {hints: [], sentences: []};
    title(line, `${e.head} -${e.relation}-> ${e.tail}: stored ${fixed(e.weight)}` +
          (kept ? `, cosine ${fixed(e.cosine)}, adapted ${fixed(e.adapted)}` : ", not kept") +
          (link.sentences && link.sentences.length ? `; sentences: ${link.sentences.join("; ")}` : "") +
          (link.hints.length ? `; became: ${link.hints.join("; ")}` : ""));
    const mx = (px[a] + px[b]) / 2, my = (py[a] + py[b]) / 2;
    if (kept && graph.edges.length <= 40) { // beside the middle of the line, on its left
      const length = Math.hypot(px[b] - px[a], py[b] - py[a]) || 1;
      const nx = -(py[b] - py[a]) / length * 9, ny = (px[b] - px[a]) / length * 9;
      shape("text", {x: mx + nx, y: my + ny + 3, class: "weight", "text-anchor": "middle"}, edgesLayer)
        .textContent = `${e.relation} ${fixed(e.adapted)}`;
    }
    const paths = link.hints.filter((h) => hintNodes.has(h)).map((hint) => {
      const hy = hintY.get(hint);
      const path = shape("path", {class: "link", d: `M${mx},${my} C${(mx + right) / 2},${my} ${(mx + right) / 2},${hy} ${right + 20},${hy}`},
                         linksLayer);
      byHint.get(hint).push(line, path);
      return [path, hintNodes.get(hint)];
    }).flat();
    line.addEventListener("mouseenter", () => lit([line, ...paths], true));
    line.addEventListener("mouseleave", () => lit([line, ...paths], false));
  });
  for (const [hint, node] of hintNodes) {
    node.addEventListener("mouseenter", () => lit([node, ...byHint.get(hint)], true));
    node.addEventListener("mouseleave", () => lit([node, ...byHint.get(hint)], false));
  }
  const keptNames = new Set(graph.edges.filter((e) => e.adapted !== null && e.adapted !== undefined)
                                       .flatMap((e) => [e.head, e.tail]));
  names.forEach((name, i) => {
    const g = shape("g", {class: `node${seeds.has(name) ? " seed" : ""}`, transform: `translate(${px[i]},${py[i]})`}, nodesLayer);
    shape("circle", {r: seeds.has(name) ? 7 : 4.5}, g);
    // A crowded graph names its seeds and the ends of its kept edges; the others on hover.
    if (count <= LABELS_UP_TO || seeds.has(name) || keptNames.has(name)) shape("text", {x: 8, y: 4}, g).textContent = name;
    title(g, seeds.has(name) ? `seed: ${name}` : `${name} (hop ${hop[i]})`);
  });
  const defs = shape("defs", {}, svg);
  const marker = shape("marker", {id: "arrow", viewBox: "0 0 10 10", refX: 14, refY: 5, markerWidth: 4, markerHeight: 4,
                                  orient: "auto-start-reverse"}, defs);
  shape("path", {d: "M0,0 L10,5 L0,10 z", fill: "#8a94a6"}, marker);
  return performance.now() - began;
}

window.planKg = {drawGraph}; // for the browser test, which times a drawing of 100 edges

$("ask").addEventListener("submit", plan);
$("all-edges").addEventListener("click", allEdges);
$("token-form").addEventListener("submit", (event) => {
  event.preventDefault();
  sessionStorage.setItem(TOKEN_KEY, $("token").value);
  $("token-form").hidden = true;
  start();
});
drawGraph({edges: [], seeds: [], links: [], hints: []});
start().catch((error) => status(`Cannot reach the server: ${error.message}`, true));
