// RobotSmith web dashboard logic: token auth, hash routing, job submission, the job list and the live job page over the /v1 REST API.
"use strict";

const TOKEN_KEY = "robotsmith.token";
const STAGES = ["design", "build", "plan", "optimise", "report", "finished"];
const TERMINAL = new Set(["done", "failed", "canceled"]);
const VIEWS = ["front", "side", "top", "iso", "iso_back"];
const JOB_POLL_MS = 1000;
const LIST_POLL_MS = 3000;
const OPTION_INPUTS = {
  seed: "#opt-seed", generations: "#opt-generations", population: "#opt-population",
  coarse: "#opt-coarse", freeze_tool: "#opt-freeze-tool", render: "#opt-render",
};
const NUMBER_OPTIONS = [["seed", true], ["generations", true], ["population", true], ["coarse", false]];
const SVG_NS = "http://www.w3.org/2000/svg";
const PLOT = { w: 720, h: 300, left: 52, right: 16, top: 34, bottom: 44 };

let builtinTasks = null; // cached GET /v1/tasks/builtin reply
let idempotencyKey = newKey(); // one per form fill, renewed after a success
let currentPage = null; // { leave() } of the page on screen

// ---------- small helpers ----------

const $ = (selector, root = document) => root.querySelector(selector);

function el(tag, props = {}, ...children) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(props)) {
    if (value == null) continue;
    if (key === "class") node.className = value;
    else if (key === "text") node.textContent = value;
    else if (key.startsWith("on")) node.addEventListener(key.slice(2), value);
    else node.setAttribute(key, value);
  }
  for (const child of children) if (child != null) node.append(child);
  return node;
}

function svgEl(tag, attrs = {}, text) {
  const node = document.createElementNS(SVG_NS, tag);
  for (const [key, value] of Object.entries(attrs)) node.setAttribute(key, String(value));
  if (text != null) node.textContent = text;
  return node;
}

const isNumber = (v) => typeof v === "number" && Number.isFinite(v);
const fmtScore = (v) => (isNumber(v) ? v.toFixed(3) : "—");
const fmtTime = (ms) => (isNumber(ms) ? new Date(ms).toLocaleString() : "—");
const safeClass = (s) => String(s || "unknown").toLowerCase().replace(/[^a-z_-]/g, "");
const clamp01 = (v) => Math.min(1, Math.max(0, v));
const isAbort = (err) => err && err.name === "AbortError";
const muted = (text) => el("p", { class: "muted", text });
const stateBadge = (state) => el("span", { class: `badge state-${safeClass(state)}`, text: state || "?" });
const withField = (message, field) => Object.assign(new Error(message), { field });

function fmtBytes(n) {
  if (!isNumber(n)) return "?";
  if (n < 1024) return `${n} B`;
  return n < 1024 * 1024 ? `${(n / 1024).toFixed(1)} kB` : `${(n / 1024 / 1024).toFixed(1)} MB`;
}

function newKey() {
  const bytes = crypto.getRandomValues(new Uint8Array(16));
  return Array.from(bytes, (b) => b.toString(16).padStart(2, "0")).join("");
}

// ---------- API ----------

function getToken() {
  try { return localStorage.getItem(TOKEN_KEY) || ""; } catch { return ""; }
}

function setToken(token) {
  try {
    if (token) localStorage.setItem(TOKEN_KEY, token);
    else localStorage.removeItem(TOKEN_KEY);
  } catch { /* storage unavailable */ }
}

// A problem+json reply as an Error with status, code, field and the detail as its message.
async function problemOf(resp) {
  let problem = null;
  try { problem = await resp.json(); } catch { /* not JSON */ }
  if (!problem || typeof problem !== "object") problem = { title: resp.statusText };
  const message = problem.detail || problem.title || `HTTP ${resp.status}`;
  return Object.assign(new Error(message), { status: resp.status, code: problem.code || "", field: problem.field || "" });
}

// Calls the API; resolves to { status, data, etag } (data is a Blob with opts.blob), rejects with a problem.
async function api(path, opts = {}) {
  const headers = new Headers(opts.headers || {});
  const token = getToken();
  if (token) headers.set("Authorization", `Bearer ${token}`);
  if (opts.etag) headers.set("If-None-Match", opts.etag);
  let body;
  if (opts.json !== undefined) {
    headers.set("Content-Type", "application/json");
    body = JSON.stringify(opts.json);
  }
  const resp = await fetch(path, { method: opts.method || "GET", headers, body, signal: opts.signal, cache: "no-store" });
  if (resp.status === 304) return { status: 304, data: null, etag: opts.etag };
  if (!resp.ok) {
    const err = await problemOf(resp);
    if (resp.status === 401 && !opts.quiet401 && token === getToken()) showTokenForm(token ? `The token was refused: ${err.message}` : "");
    throw err;
  }
  let data = null;
  if (opts.blob) data = await resp.blob();
  else if (resp.status !== 204) data = await resp.json();
  return { status: resp.status, data, etag: resp.headers.get("ETag") };
}

// ---------- auth box ----------

function showTokenForm(message) {
  $("#auth-user").hidden = true;
  $("#token-forget").hidden = !getToken();
  $("#token-form").hidden = false;
  $("#auth-message").textContent = message || "";
  $("#auth-message").hidden = !message;
}

function showSignedIn(me) {
  const open = me.auth === "open";
  $("#token-form").hidden = true;
  $("#auth-user").hidden = false;
  $("#auth-user").textContent = open ? "Open server (no token needed)" : `Signed in as ${me.name || "?"}${me.admin ? " (admin)" : ""}`;
  $("#token-forget").hidden = open;
}

async function checkAuth() {
  try {
    showSignedIn((await api("/v1/me", { quiet401: true })).data || {});
  } catch (err) {
    if (err.status === 401) showTokenForm(getToken() ? `The stored token was refused: ${err.message}` : "");
    else showTokenForm(`Could not reach the API: ${err.message}`);
  }
}

async function reloadAfterTokenChange(token) {
  setToken(token);
  builtinTasks = null;
  await checkAuth();
  route();
}

function setupAuthBox() {
  $("#token-form").addEventListener("submit", (event) => {
    event.preventDefault();
    const token = $("#token-input").value.trim();
    $("#token-input").value = "";
    reloadAfterTokenChange(token);
  });
  $("#token-forget").addEventListener("click", (event) => {
    event.preventDefault();
    reloadAfterTokenChange("");
  });
}

// ---------- routing ----------

function mount(templateSelector, title) {
  $("#view").replaceChildren($(templateSelector).content.cloneNode(true));
  document.title = title;
  window.scrollTo(0, 0);
}

function route() {
  if (currentPage) currentPage.leave();
  const match = location.hash.match(/^#\/jobs\/(\d+)\/?$/);
  currentPage = match ? showJobPage(Number(match[1])) : showListPage();
}

// ---------- list page: submit form ----------

function setupForm() {
  const form = $("#submit-form");
  for (const radio of form.querySelectorAll('input[name="task-kind"]')) radio.addEventListener("change", syncTaskKind);
  $("#builtin-select").addEventListener("change", showGoal);
  const unmark = (event) => event.target.classList.remove("invalid");
  form.addEventListener("input", unmark);
  form.addEventListener("change", unmark);
  form.addEventListener("submit", submitForm);
  syncTaskKind();
  loadBuiltinTasks();
}

function syncTaskKind() {
  const json = $("#task-kind-json").checked;
  $("#task-json-field").hidden = !json;
  $("#builtin-field").hidden = json;
}

async function loadBuiltinTasks() {
  const select = $("#builtin-select");
  try {
    if (!builtinTasks) builtinTasks = (await api("/v1/tasks/builtin")).data.tasks || [];
  } catch (err) {
    select.replaceChildren(el("option", { value: "", text: "(unavailable)" }));
    $("#builtin-goal", select.parentElement).textContent = `Could not load the built-in tasks: ${err.message}`;
    return;
  }
  select.replaceChildren(...builtinTasks.map((t) => el("option", { value: t.name, text: t.name })));
  showGoal();
}

function showGoal() {
  const select = $("#builtin-select");
  if (!select) return; // the page was left meanwhile
  const task = (builtinTasks || []).find((t) => t.name === select.value);
  $("#builtin-goal").textContent = task ? task.goal : "";
}

function readTask() {
  if (!$("#task-kind-json").checked) {
    if (!$("#builtin-select").value) throw withField("Choose a built-in task.", "task");
    return $("#builtin-select").value;
  }
  const text = $("#task-json").value;
  if (!text.trim()) throw withField("Paste a task document (JSON) first.", "task");
  let task;
  try {
    task = JSON.parse(text);
  } catch (err) {
    throw withField(`The task is not valid JSON: ${err.message}`, "task");
  }
  if (!task || typeof task !== "object" || Array.isArray(task)) {
    throw withField("The task JSON must be an object (a whole task document).", "task");
  }
  return task;
}

function readOptions() {
  const options = {};
  for (const [name, integer] of NUMBER_OPTIONS) {
    const raw = $(OPTION_INPUTS[name]).value.trim();
    const value = Number(raw);
    const field = `options.${name}`;
    if (raw === "" || !Number.isFinite(value)) throw withField(`${field}: enter a number`, field);
    if (integer && !Number.isInteger(value)) throw withField(`${field}: must be a whole number, got ${raw}`, field);
    options[name] = value;
  }
  options.freeze_tool = $("#opt-freeze-tool").checked;
  options.render = $("#opt-render").checked;
  return options;
}

// The form control a problem's `field` points at, if any.
function inputForField(field) {
  if (!field) return null;
  if (field.startsWith("options.")) {
    const selector = OPTION_INPUTS[field.slice("options.".length).split(/[.[]/)[0]];
    return selector ? $(selector) : null;
  }
  if (field.startsWith("task")) return $("#task-kind-json").checked ? $("#task-json") : $("#builtin-select");
  return null;
}

function clearFormError() {
  $("#form-error").hidden = true;
  $("#form-error").replaceChildren();
  for (const node of document.querySelectorAll("#submit-form .invalid")) node.classList.remove("invalid");
}

function showFormError(message, field) {
  const box = $("#form-error");
  box.replaceChildren(el("span", { text: message }));
  if (field && !message.includes(field)) box.append(el("span", { class: "field-name", text: ` (field ${field})` }));
  box.hidden = false;
  const input = inputForField(field);
  if (input) {
    input.classList.add("invalid");
    input.focus();
  }
}

async function submitForm(event) {
  event.preventDefault();
  clearFormError();
  let body;
  try {
    body = { task: readTask(), options: readOptions() };
  } catch (err) {
    return showFormError(err.message, err.field);
  }
  const button = $("#submit-button");
  button.disabled = true;
  button.textContent = "Submitting…";
  try {
    const headers = { "Idempotency-Key": idempotencyKey };
    const { data } = await api("/v1/tasks", { method: "POST", json: body, headers });
    idempotencyKey = newKey();
    location.hash = `#/jobs/${data.job_id}`;
  } catch (err) {
    if (err.field === "Idempotency-Key") idempotencyKey = newKey(); // the key made another job: the next try is new
    showFormError(err.message, err.field);
  } finally {
    button.disabled = false;
    button.textContent = "Submit job";
  }
}

// ---------- list page: jobs table ----------

function showListPage() {
  mount("#list-template", "RobotSmith");
  const page = { stopped: false, timer: 0, controller: new AbortController(), jobs: new Map(), next: null, more: false };
  setupForm();
  $("#load-more").addEventListener("click", () => loadMoreJobs(page));
  pollJobList(page);
  return { leave: () => { page.stopped = true; clearTimeout(page.timer); page.controller.abort(); } };
}

async function pollJobList(page) {
  if (!document.hidden || page.jobs.size === 0) {
    try {
      const { data } = await api("/v1/jobs?limit=50", { signal: page.controller.signal });
      for (const job of data.jobs || []) page.jobs.set(job.id, job);
      if (!page.more) page.next = data.next || null;
      renderJobList(page);
      $("#jobs-status").textContent = `updated ${new Date().toLocaleTimeString()}`;
    } catch (err) {
      if (isAbort(err)) return;
      $("#jobs-status").textContent = `Could not load jobs: ${err.message}`;
    }
  }
  if (!page.stopped) page.timer = setTimeout(() => pollJobList(page), LIST_POLL_MS);
}

async function loadMoreJobs(page) {
  const button = $("#load-more");
  if (!page.next) return;
  button.disabled = true;
  try {
    const { data } = await api(page.next, { signal: page.controller.signal });
    for (const job of data.jobs || []) page.jobs.set(job.id, job);
    page.next = data.next || null;
    page.more = true;
    renderJobList(page);
  } catch (err) {
    if (!isAbort(err)) $("#jobs-status").textContent = `Could not load more jobs: ${err.message}`;
  } finally {
    button.disabled = false;
  }
}

function renderJobList(page) {
  const jobs = [...page.jobs.values()].sort((a, b) => b.id - a.id);
  $("#jobs-table tbody").replaceChildren(...jobs.map(jobRow));
  $("#jobs-empty").hidden = jobs.length > 0;
  $("#load-more").hidden = !page.next;
}

function jobRow(job) {
  return el("tr", {},
    el("td", {}, el("a", { href: `#/jobs/${job.id}`, text: String(job.id) })),
    el("td", { text: job.task || "—" }),
    el("td", {}, stateBadge(job.state)),
    el("td", { text: job.stage || "—" }),
    el("td", { text: `${job.generations_done ?? 0}/${job.generations ?? "?"}` }),
    el("td", { class: "num", text: fmtScore(job.best_score) }),
    el("td", { text: fmtTime(job.created_ms) }));
}

// ---------- job page: polling ----------

function showJobPage(id) {
  mount("#job-template", `Job ${id} · RobotSmith`);
  $("#job-title").textContent = `Job ${id}`;
  const ctx = {
    id, stopped: false, timer: 0, controller: new AbortController(), etag: null, job: null, design: null,
    artifacts: [], artifactsKey: null, loaded: new Set(), blobUrls: [], criticLoaded: false, selected: null,
  };
  $("#cancel-button").addEventListener("click", () => cancelJob(ctx));
  pollJob(ctx);
  return {
    leave: () => {
      ctx.stopped = true;
      clearTimeout(ctx.timer);
      ctx.controller.abort();
      for (const url of ctx.blobUrls) URL.revokeObjectURL(url);
    },
  };
}

// One poll: GET the job with If-None-Match; on a change refresh the rest; the next poll starts after this one ends.
async function pollJob(ctx) {
  if (ctx.stopped) return;
  if (!document.hidden || !ctx.job) {
    try {
      const reply = await api(`/v1/jobs/${ctx.id}`, { etag: ctx.etag, signal: ctx.controller.signal });
      if (reply.status !== 304) {
        ctx.etag = reply.etag;
        ctx.job = reply.data;
        renderJobHead(ctx.job);
      }
      if (TERMINAL.has(ctx.job.state)) {
        await refreshDetails(ctx, true); // one last refresh of everything, then stop
        return;
      }
      if (reply.status !== 304) await refreshDetails(ctx, false);
    } catch (err) {
      if (isAbort(err)) return;
      if (err.status === 404) return showJobMissing(ctx, err);
      showNotice(`Could not refresh the job: ${err.message}`, true);
    }
  }
  if (!ctx.stopped) ctx.timer = setTimeout(() => pollJob(ctx), JOB_POLL_MS);
}

async function refreshDetails(ctx, final) {
  const steps = [refreshGenerations(ctx), refreshArtifacts(ctx, final)];
  if (final || (!ctx.design && STAGES.indexOf(ctx.job.stage) > 0)) steps.push(refreshDesign(ctx, final));
  else renderNotes(ctx);
  const failed = (await Promise.allSettled(steps)).find((r) => r.status === "rejected" && !isAbort(r.reason));
  if (ctx.stopped) return;
  if (failed) showNotice(`Part of the page could not be refreshed: ${failed.reason.message}`, true);
  else if ($("#job-notice").classList.contains("error-text")) showNotice(""); // an earlier failure is over
}

function showNotice(text, isError = false) {
  const notice = $("#job-notice");
  if (!notice) return;
  notice.textContent = text;
  notice.hidden = !text;
  notice.classList.toggle("error-text", isError);
}

function showJobMissing(ctx, err) {
  $("#job-page").replaceChildren(
    el("p", { class: "back" }, el("a", { href: "#/", text: "← All jobs" })),
    el("div", { class: "card" }, el("h2", { text: `Job ${ctx.id}` }), el("p", { class: "error-text", text: err.message })));
}

async function cancelJob(ctx) {
  if (!window.confirm(`Cancel job ${ctx.id}?`)) return;
  const button = $("#cancel-button");
  button.disabled = true;
  try {
    const { data } = await api(`/v1/jobs/${ctx.id}/cancel`, { method: "POST", signal: ctx.controller.signal });
    ctx.job = data;
    ctx.etag = null; // the next poll reloads everything
    renderJobHead(data);
    showNotice("Cancel requested.");
  } catch (err) {
    if (!isAbort(err)) showNotice(err.message, true);
  } finally {
    button.disabled = false;
  }
}

// ---------- job page: header ----------

function renderJobHead(job) {
  const result = job.result || {};
  $("#job-title").textContent = `Job ${job.id} · ${job.task}`;
  $("#job-state").className = `badge state-${safeClass(job.state)}`;
  $("#job-state").textContent = job.state;
  $("#job-stage").textContent = job.stage || "—";
  $("#job-generations").textContent = `${job.generations_done ?? 0} / ${job.generations ?? "?"}`;
  $("#job-best").textContent = fmtScore(job.best_score);
  $("#job-initial").textContent = fmtScore(result.initial_score && result.initial_score.p);
  $("#job-success").textContent = typeof result.success === "boolean" ? (result.success ? "yes" : "no") : "—";
  $("#job-created").textContent = fmtTime(job.created_ms);
  $("#job-updated").textContent = fmtTime(job.updated_ms);
  $("#job-progress").value = isNumber(job.progress) ? clamp01(job.progress) : 0;
  $("#job-error").textContent = job.error || "";
  $("#job-error").hidden = !job.error;
  $("#cancel-button").hidden = !(job.state === "queued" || job.state === "running");
  renderStageStrip(job);
}

function renderStageStrip(job) {
  const current = STAGES.indexOf(job.stage);
  $("#stage-strip").replaceChildren(...STAGES.map((stage, i) => {
    let cls = i < current || (i === current && stage === "finished") ? "done" : "";
    if (i === current) cls += ` current ${TERMINAL.has(job.state) ? safeClass(job.state) : ""}`;
    return el("li", { class: cls.trim(), text: stage, "aria-current": i === current ? "step" : null });
  }));
}

// ---------- job page: generations, plot, candidates ----------

async function refreshGenerations(ctx) {
  const { data } = await api(`/v1/jobs/${ctx.id}/generations`, { signal: ctx.controller.signal });
  const generations = data.generations || [];
  const result = ctx.job.result || {};
  const start = (result.search_initial_score || result.initial_score || {}).p;
  drawPlot($("#plot"), generations, ctx.job.generations, start);
  $("#generations-table tbody").replaceChildren(...generations.map((g) => generationRow(ctx, g)));
}

function generationRow(ctx, g) {
  const row = el("tr", { class: "generation", tabindex: "0", "data-index": String(g.index) },
    el("td", { text: String(g.index) }),
    el("td", { class: "num", text: fmtScore(g.best) }),
    el("td", { class: "num", text: fmtScore(g.mean) }),
    el("td", { class: "num", text: fmtScore(g.worst) }));
  row.classList.toggle("selected", g.index === ctx.selected);
  row.addEventListener("click", () => showCandidates(ctx, g.index));
  row.addEventListener("keydown", (e) => { if (e.key === "Enter") showCandidates(ctx, g.index); });
  return row;
}

async function showCandidates(ctx, index) {
  ctx.selected = index;
  for (const row of document.querySelectorAll("#generations-table tr.generation")) {
    row.classList.toggle("selected", row.dataset.index === String(index));
  }
  const box = $("#candidates");
  box.replaceChildren(muted(`Loading the candidates of generation ${index}…`));
  try {
    const url = `/v1/jobs/${ctx.id}/candidates?generation=${index}`;
    const { data } = await api(url, { signal: ctx.controller.signal });
    if (ctx.selected === index) box.replaceChildren(candidatesTable(data, (ctx.job.result || {}).names));
  } catch (err) {
    if (!isAbort(err)) box.replaceChildren(el("p", { class: "error-text", text: err.message }));
  }
}

function candidatesTable(data, names) {
  const candidates = data.candidates || [];
  const fmtParam = (v) => (isNumber(v) ? v.toPrecision(3) : String(v));
  const rows = candidates.map((c) => {
    const params = Array.isArray(c.parameters) ? c.parameters : [];
    const full = params.map((v, i) => `${(names && names[i]) || `x${i}`} = ${v}`).join("\n");
    const shown = Array.isArray(c.parameters) ? params.map(fmtParam).join(", ") : JSON.stringify(c.parameters ?? null);
    return el("tr", {},
      el("td", { text: String(c.index) }),
      el("td", {}, el("span", { class: `badge small status-${safeClass(c.status)}`, text: c.status || "?" })),
      el("td", { class: "num", text: fmtScore(c.score) }),
      el("td", { text: c.worker || "—" }),
      el("td", { class: "num", text: isNumber(c.seconds) ? c.seconds.toFixed(1) : "—" }),
      el("td", { class: "params", title: full || shown, text: shown }),
      el("td", { text: c.reason || "" }));
  });
  const columns = [["#"], ["Status"], ["Score", "num"], ["Worker"], ["Seconds", "num"], ["Parameters"], ["Reason"]];
  const head = el("tr", {}, ...columns.map(([text, cls]) => el("th", { text, class: cls })));
  return el("div", {},
    el("h4", { text: `Generation ${data.generation} · ${candidates.length} candidates` }),
    el("div", { class: "table-scroll" },
      el("table", { class: "data candidates" }, el("thead", {}, head), el("tbody", {}, ...rows))));
}

// Best, mean and (faint) worst score per generation; x spans the planned generations so the plot grows in place.
// The start's score (on the search's grid, once the job has a result) is a dashed line.
function drawPlot(svg, generations, planned, start) {
  const { w, h, left, right, top, bottom } = PLOT;
  const last = Math.max(1, (planned || 0) - 1, ...generations.map((g) => g.index));
  const x = (i) => left + (i / last) * (w - left - right);
  const y = (v) => top + (1 - clamp01(v)) * (h - top - bottom);
  const midX = (left + w - right) / 2;
  const midY = (top + h - bottom) / 2;
  const nodes = [];
  for (const v of [0, 0.25, 0.5, 0.75, 1]) {
    nodes.push(svgEl("line", { class: "grid", x1: left, x2: w - right, y1: y(v), y2: y(v) }));
    nodes.push(svgEl("text", { class: "tick", x: left - 8, y: y(v) + 4, "text-anchor": "end" }, v.toFixed(2)));
  }
  const step = Math.max(1, Math.ceil((last + 1) / 12));
  for (let i = 0; i <= last; i += step) {
    nodes.push(svgEl("line", { class: "grid grid-x", x1: x(i), x2: x(i), y1: top, y2: h - bottom }));
    nodes.push(svgEl("text", { class: "tick", x: x(i), y: h - bottom + 16, "text-anchor": "middle" }, String(i)));
  }
  nodes.push(svgEl("line", { class: "axis", x1: left, x2: w - right, y1: h - bottom, y2: h - bottom }));
  nodes.push(svgEl("line", { class: "axis", x1: left, x2: left, y1: top, y2: h - bottom }));
  nodes.push(svgEl("text", { class: "axis-label", x: midX, y: h - 6, "text-anchor": "middle" }, "generation"));
  nodes.push(svgEl("text", { class: "axis-label", x: 14, y: midY, "text-anchor": "middle", transform: `rotate(-90 14 ${midY})` }, "score"));
  if (isNumber(start)) {
    const line = svgEl("line", { class: "series start", x1: left, x2: w - right, y1: y(start), y2: y(start) });
    line.append(svgEl("title", {}, `the start: ${fmtScore(start)}`));
    nodes.push(line);
  }
  for (const key of ["worst", "mean", "best"]) nodes.push(...seriesNodes(generations, key, x, y));
  nodes.push(...legendNodes(w - right, isNumber(start)));
  if (!generations.length) nodes.push(svgEl("text", { class: "empty", x: midX, y: midY, "text-anchor": "middle" }, "No generations yet"));
  svg.replaceChildren(...nodes);
}

function seriesNodes(generations, key, x, y) {
  const points = generations.filter((g) => isNumber(g[key])).map((g) => [x(g.index), y(g[key]), g]);
  const nodes = [];
  if (points.length) nodes.push(svgEl("polyline", { class: `series ${key}`, points: points.map(([px, py]) => `${px},${py}`).join(" ") }));
  for (const [px, py, g] of points) {
    const dot = svgEl("circle", { class: `dot ${key}`, cx: px, cy: py, r: key === "worst" ? 2.5 : 3.5 });
    dot.append(svgEl("title", {}, `generation ${g.index}: ${key} ${fmtScore(g[key])}`));
    nodes.push(dot);
  }
  return nodes;
}

function legendNodes(rightEdge, withStart) {
  const keys = withStart ? ["start", "best", "mean", "worst"] : ["best", "mean", "worst"];
  return keys.flatMap((key, i) => {
    const x0 = rightEdge - (keys.length - i) * 78;
    return [svgEl("line", { class: `series ${key}`, x1: x0, x2: x0 + 22, y1: 14, y2: 14 }), svgEl("text", { class: "legend", x: x0 + 28, y: 18 }, key)];
  });
}

// ---------- job page: artifacts, renders, downloads ----------

const findArtifact = (ctx, name) => ctx.artifacts.find((a) => a.name === name);

async function refreshArtifacts(ctx, final) {
  const { data } = await api(`/v1/jobs/${ctx.id}/artifacts`, { signal: ctx.controller.signal });
  ctx.artifacts = data.artifacts || [];
  renderDownloads(ctx);
  const results = await Promise.allSettled([loadRenders(ctx), renderRollout(ctx), loadTool3d(ctx), loadCritic(ctx, final)]);
  const failed = results.find((r) => r.status === "rejected");
  if (failed) throw failed.reason;
}

// Artifacts need the bearer header, so <img> gets them as blob: URLs (once per name and size).
async function showArtifactImage(ctx, artifact, img) {
  const key = `${artifact.name}:${artifact.bytes}`;
  if (ctx.loaded.has(key)) return;
  ctx.loaded.add(key);
  try {
    const { data } = await api(artifact.url, { blob: true, signal: ctx.controller.signal });
    const url = URL.createObjectURL(data);
    ctx.blobUrls.push(url);
    img.src = url;
    img.hidden = false;
  } catch (err) {
    ctx.loaded.delete(key);
    throw err;
  }
}

async function loadRenders(ctx) {
  const renders = (ctx.job.result || {}).renders;
  if (typeof renders === "string") {
    $("#renders-note").textContent = renders;
    $("#renders-note").hidden = false;
    $("#render-grid").hidden = true;
    return;
  }
  const terminal = TERMINAL.has(ctx.job.state);
  await Promise.all(VIEWS.map(async (view) => {
    const img = $(`img.render[data-view="${view}"]`);
    const placeholder = $(".placeholder", img.parentElement);
    const artifact = findArtifact(ctx, `renders/${view}.png`);
    if (!artifact) {
      placeholder.textContent = terminal ? "No render of this view." : "Waiting for the render…";
      return;
    }
    await showArtifactImage(ctx, artifact, img);
    placeholder.hidden = true;
  }));
}

async function renderRollout(ctx) {
  const box = $("#rollout");
  const artifact = findArtifact(ctx, "rollout.gif");
  if (!artifact) return box.replaceChildren(muted("No rollout GIF for this job."));
  if ($("img", box)) return;
  const img = el("img", { class: "rollout-gif", alt: "Rollout of the best design in simulation" });
  await showArtifactImage(ctx, artifact, img);
  box.replaceChildren(el("figure", {}, img, el("figcaption", { text: "the best candidate's rollout (2x real time)" })));
}

// The tool in 3D from its GLB (viewer.js), once the job has kept one.
async function loadTool3d(ctx) {
  const box = $("#tool-3d-note");
  const canvas = $("#tool-3d");
  const artifact = findArtifact(ctx, "tool.glb");
  if (!artifact) {
    box.textContent = TERMINAL.has(ctx.job.state) ? "This job kept no 3D model of its tool." : "Waiting for the best tool…";
    return;
  }
  const key = `${artifact.name}:${artifact.bytes}`;
  if (ctx.loaded.has(key)) return;
  ctx.loaded.add(key);
  try {
    const { data } = await api(artifact.url, { blob: true, signal: ctx.controller.signal });
    canvas.hidden = false;
    ctx.viewer = ctx.viewer || new window.ToolViewer(canvas);
    ctx.viewer.load(await data.arrayBuffer());
    box.textContent = "Drag to turn, scroll to zoom. Orange: the part the gripper holds.";
  } catch (err) {
    ctx.loaded.delete(key);
    box.textContent = `No 3D view: ${err.message}`;
  }
}

function renderDownloads(ctx) {
  const key = ctx.artifacts.map((a) => `${a.name}:${a.bytes}`).join("|");
  if (key === ctx.artifactsKey) return;
  ctx.artifactsKey = key;
  if (!ctx.artifacts.length) return $("#downloads").replaceChildren(muted("No artifacts yet."));
  $("#downloads").replaceChildren(...ctx.artifacts.map((artifact) => {
    const button = el("button", { class: "download", type: "button", title: artifact.media_type },
      el("span", { class: "name", text: artifact.name }),
      el("span", { class: "size", text: fmtBytes(artifact.bytes) }));
    button.addEventListener("click", () => downloadArtifact(artifact, button));
    return button;
  }));
}

async function downloadArtifact(artifact, button) {
  button.disabled = true;
  try {
    const { data } = await api(artifact.url, { blob: true });
    const url = URL.createObjectURL(data);
    const link = el("a", { href: url, download: artifact.name.replace(/\//g, "_") });
    document.body.append(link);
    link.click();
    link.remove();
    setTimeout(() => URL.revokeObjectURL(url), 30000);
  } catch (err) {
    showNotice(`Could not download ${artifact.name}: ${err.message}`, true);
  } finally {
    button.disabled = false;
  }
}

// ---------- job page: design and critic ----------

async function refreshDesign(ctx, final) {
  try {
    ctx.design = (await api(`/v1/jobs/${ctx.id}/design`, { signal: ctx.controller.signal })).data;
    $("#design-json").textContent = JSON.stringify(ctx.design, null, 2);
  } catch (err) {
    if (err.status !== 404) throw err;
    $("#design-json").textContent = final ? "This job has no design document." : "The design is not ready yet.";
  } finally {
    renderNotes(ctx);
  }
}

function renderNotes(ctx) {
  const design = ctx.design || {};
  const result = (ctx.job && ctx.job.result) || {};
  const note = design.note || result.note;
  const rationale = (design.proposal && design.proposal.rationale) || result.rationale;
  const parts = [];
  if (note) parts.push(el("h4", { text: "Designer's note" }), el("p", { class: "prose", text: String(note) }));
  // The model designer's note is its rationale: one text, not the same twice.
  if (rationale && String(rationale).trim() !== String(note || "").trim()) {
    const text = typeof rationale === "string" ? rationale : JSON.stringify(rationale, null, 2);
    parts.push(el("h4", { text: "Rationale" }), el("p", { class: "prose", text }));
  }
  $("#designer-notes").replaceChildren(...(parts.length ? parts : [muted("No designer note yet.")]));
}

async function loadCritic(ctx, final) {
  const box = $("#critic-rounds");
  const artifact = findArtifact(ctx, "critic.json");
  if (!artifact) return box.replaceChildren(muted("No critic rounds (offline designer)."));
  if (ctx.criticLoaded && !final) return;
  const text = await (await api(artifact.url, { blob: true, signal: ctx.controller.signal })).data.text();
  let doc = null;
  try { doc = JSON.parse(text); } catch { /* shown as text */ }
  box.replaceChildren(el("h4", { text: "Critic" }), ...criticNodes(ctx, doc, text));
  ctx.criticLoaded = true;
}

// critic.json's rounds (a list, or {rounds: [...]}), each with the critic's verdict, the
// changes it asked for, the proposer's rationale and the five renders it looked at
// (rounds/N/VIEW.png, when the job kept them); anything else as pretty JSON.
function criticNodes(ctx, doc, text) {
  const rounds = Array.isArray(doc) ? doc : doc && Array.isArray(doc.rounds) ? doc.rounds : null;
  if (!rounds) return [el("pre", { class: "json", text: doc ? JSON.stringify(doc, null, 2) : text })];
  if (!rounds.length) return [muted("The critic ran no rounds.")];
  return rounds.map((round, i) => {
    const r = round && typeof round === "object" ? round : {};
    const v = r.verdict && typeof r.verdict === "object" ? r.verdict : { verdict: r.verdict };
    const head = el("div", { class: "round-head" }, el("strong", { text: `Round ${i + 1}` }),
      v.verdict ? el("span", { class: `badge small verdict-${safeClass(v.verdict)}`, text: String(v.verdict) }) : null);
    const parts = [head];
    if (Array.isArray(v.changes) && v.changes.length) {
      parts.push(el("ul", { class: "changes" }, ...v.changes.map((c) => el("li", { text: String(c) }))));
    }
    if (r.rationale) parts.push(el("p", { class: "prose", text: String(r.rationale) }));
    const views = VIEWS.map((view) => [view, findArtifact(ctx, `rounds/${i + 1}/${view}.png`)]).filter(([, a]) => a);
    if (views.length) {
      parts.push(el("div", { class: "round-renders" }, ...views.map(([view, artifact]) => {
        const img = el("img", { class: "round-render", alt: `Round ${i + 1}, ${view} view`, hidden: true });
        showArtifactImage(ctx, artifact, img).catch(() => {});
        return el("figure", {}, img, el("figcaption", { text: view }));
      })));
    }
    if (!r.rationale && !v.verdict) parts.push(el("pre", { class: "json", text: JSON.stringify(round, null, 2) }));
    return el("div", { class: "round" }, ...parts);
  });
}

// ---------- start ----------

setupAuthBox();
window.addEventListener("hashchange", route);
checkAuth();
route();
