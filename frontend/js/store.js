// Shared state: the catalogue (algorithms, presets, scenarios, options), the jobs and their
// convergence histories, kept current over the websockets of docs/API.md.
import { api, openSocket } from "./api.js";
import { ACTIVE_STATUSES } from "./util.js";

class Emitter {
  constructor() { this.handlers = new Map(); }
  on(event, fn) {
    if (!this.handlers.has(event)) this.handlers.set(event, new Set());
    this.handlers.get(event).add(fn);
    return () => this.handlers.get(event).delete(fn);
  }
  emit(event, ...args) {
    for (const fn of this.handlers.get(event) || []) {
      try { fn(...args); } catch (err) { console.warn("handler failed", err); }
    }
  }
}

export const bus = new Emitter();

export const catalog = {
  algorithms: [], presets: { fuzzy: [], pid: [], parameters: [] }, scenarios: [], options: [], profiles: [],
  costFields: [],
};

export async function loadCatalog() {
  const [algorithms, presets, scenarios, options, profiles, costFields] = await Promise.all([
    api.get("api/algorithms"), api.get("api/presets"), api.get("api/scenarios"), api.get("api/options"),
    api.get("api/profiles"), api.get("api/cost-fields"),
  ]);
  Object.assign(catalog, { algorithms, presets, scenarios, options, profiles, costFields });
  return catalog;
}

/** The labels of the cost form's choices: the scenarios' own, the aggregates in words. */
export function costChoiceLabels() {
  return {
    scenario: Object.fromEntries(catalog.scenarios.map((s) => [s.name, s.label])),
    robust_aggregate: { mean: "the mean", worst: "the worst" },
  };
}

export function profileByName(name) {
  return catalog.profiles.find((p) => p.name === name) || catalog.profiles[0] || null;
}

/** The PID preset tuned for a profile (the first one if none is). */
export function pidPresetFor(profile) {
  const pid = catalog.presets.pid;
  return (pid.find((p) => p.profile === profile) || pid[0])?.name;
}

/** The profile whose rotors have limits (the rig) and its largest thrust [N], or null. */
export function rigRotors() {
  const rig = catalog.profiles.find((p) => p.options.rotor_limits);
  if (!rig) return null;
  const value = (name) => (name in rig.options ? rig.options[name] : catalog.options.find((s) => s.name === name)?.default);
  return { label: rig.label, limit: Math.max(Math.abs(value("rotor_thrust_min")), Math.abs(value("rotor_thrust_max"))) };
}

export function algorithmLabel(name) {
  const info = catalog.algorithms.find((a) => a.name === name);
  return info ? info.label : name;
}

// ---------------------------------------------------------------- jobs
export const jobs = new Map(); // id -> JobPublic
let jobsSocket = null;
let pollTimer = null;

/** True if `next` is an older view of the job than `previous`. Replies can overtake each other
 * (a DELETE's "running, cancel requested" arrives after the stream's "cancelled"): a job that
 * has ended never becomes active again, and within one status the iteration only grows. */
function isStale(next, previous) {
  if (!previous) return false;
  if (!ACTIVE_STATUSES.has(previous.status) && ACTIVE_STATUSES.has(next.status)) return true;
  return previous.status === next.status && (next.iteration ?? 0) < (previous.iteration ?? 0);
}

export function putJob(job) {
  const previous = jobs.get(job.id);
  if (isStale(job, previous)) return;
  jobs.set(job.id, job);
  bus.emit("job", job, previous);
}

export async function refreshJobs() {
  const page = await api.get("api/jobs?offset=0&limit=200");
  for (const job of page.items) putJob(job);
  bus.emit("jobs", jobs);
  return page;
}

export function startJobStream() {
  if (jobsSocket) return;
  let failures = 0;
  jobsSocket = openSocket("ws/jobs", {
    onMessage(msg) {
      if (msg.type === "snapshot") {
        for (const job of msg.items || []) putJob(job);
        bus.emit("jobs", jobs);
      } else if (msg.type === "job" && msg.job) {
        putJob(msg.job);
        bus.emit("jobs", jobs);
      } else if (msg.type === "viewer") {
        bus.emit("viewer-owner", msg); // another browser (or this one) loaded the shared 3D scene
      }
    },
    onState(state) {
      bus.emit("connection", state);
      if (state === "open") {
        failures = 0;
        if (pollTimer) { clearInterval(pollTimer); pollTimer = null; }
      } else if (state === "reconnecting") {
        failures += 1;
        // Without the stream, keep the table current by polling.
        if (!pollTimer) pollTimer = setInterval(() => refreshJobs().catch(() => {}), 2000);
      }
    },
  });
}

export function sortedJobs() {
  return [...jobs.values()].sort((a, b) => b.id - a.id);
}

export function jobTitle(job) {
  const algo = algorithmLabel(job.request?.algorithm);
  return job.label ? `${job.label} (${algo})` : `${algo}, ${job.request?.scenario ?? ""}`;
}

// ---------------------------------------------------------------- histories
// id -> {items: [...], done: bool, socket, loading: Promise}
const histories = new Map();

/** The convergence history of a job, kept live while it runs. Emits "history"(id, items). */
export function watchHistory(id) {
  let entry = histories.get(id);
  if (entry) return entry;
  entry = { items: [], done: false, socket: null, error: null };
  histories.set(id, entry);
  const job = jobs.get(id);
  if (job && !ACTIVE_STATUSES.has(job.status)) {
    entry.done = true;
    api.get(`api/jobs/${id}/history`).then((items) => {
      entry.items = items || [];
      bus.emit("history", id, entry.items);
    }).catch((err) => {
      entry.error = err.message;
      bus.emit("history", id, entry.items);
    });
    return entry;
  }
  entry.socket = openSocket(`ws/jobs/${id}`, {
    reconnect: false,
    onMessage(msg) {
      if (msg.type === "history") {
        entry.items = msg.items || [];
      } else if (msg.type === "iteration" && msg.item) {
        const last = entry.items.at(-1);
        if (!last || msg.item.iteration > last.iteration) entry.items.push(msg.item);
      } else if (msg.type === "final") {
        entry.done = true;
        if (msg.job) putJob(msg.job);
        bus.emit("jobs", jobs);
      }
      bus.emit("history", id, entry.items);
    },
    onClose() {
      entry.socket = null;
      // Fill any gap from the REST endpoint once the stream ends.
      api.get(`api/jobs/${id}/history`).then((items) => {
        if (items && items.length >= entry.items.length) entry.items = items;
        entry.done = !ACTIVE_STATUSES.has(jobs.get(id)?.status);
        if (!entry.done) histories.delete(id); // stream dropped early: reopen on next watch
        bus.emit("history", id, entry.items);
      }).catch(() => {});
    },
  });
  return entry;
}

export function historyOf(id) {
  return histories.get(id)?.items || [];
}

export async function cancelJob(id) {
  const job = await api.del(`api/jobs/${id}`);
  putJob(job);
  bus.emit("jobs", jobs);
  return jobs.get(id) ?? job; // the stream may already have said "cancelled"
}
