// The backend's REST and websocket API (docs/API.md). Relative URLs only.

export class ApiError extends Error {
  /**
   * @param {number} status HTTP status (0: network error)
   * @param {string} message human-readable summary
   * @param {Array<{field: string[], msg: string}>} fields per-field messages (422)
   */
  constructor(status, message, fields = []) {
    super(message);
    this.status = status;
    this.fields = fields;
  }
}

// Pydantic's own sentences, in the app's words (the app's style: "field: must be at least 1,
// got -5"): the service's messages for its own checks read that way already; these are the
// ones pydantic words for types and limits. Each entry: the error's type -> (limit, got) ->
// the message without the field's name. The service keeps pydantic's text (API clients and its
// tests read it); the dashboard shows this.
const num = (text) => (/(-?[\d.]+(?:e[-+]?\d+)?)\s*$/i.exec(text) || [])[1];
const gotText = (value) => (value === undefined ? "" : `, got ${typeof value === "string" ? JSON.stringify(value) : JSON.stringify(value)}`);
const PYDANTIC_WORDS = {
  greater_than_equal: (m, got) => `must be at least ${num(m)}${gotText(got)}`,
  greater_than: (m, got) => `must be greater than ${num(m)}${gotText(got)}`,
  less_than_equal: (m, got) => `must be at most ${num(m)}${gotText(got)}`,
  less_than: (m, got) => `must be less than ${num(m)}${gotText(got)}`,
  too_short: (m, got) => {
    const [, n, kind] = /at least (\d+) (item|character)/.exec(m) || [];
    if (!n) return null;
    const count = Array.isArray(got) || typeof got === "string" ? got.length : (/not (\d+)/.exec(m) || [])[1];
    return `needs at least ${n} ${kind}${n === "1" ? "" : "s"}${count === undefined ? "" : count === 0 || count === "0" ? ", got none" : `, got ${count}`}`;
  },
  too_long: (m, got) => {
    const [, n, kind] = /at most (\d+) (item|character)/.exec(m) || [];
    if (!n) return null;
    const count = Array.isArray(got) || typeof got === "string" ? got.length : (/not (\d+)/.exec(m) || [])[1];
    return `takes at most ${n} ${kind}${n === "1" ? "" : "s"}${count === undefined ? "" : `, got ${count}`}`;
  },
  missing: () => "required; enter a value",
  float_parsing: (m, got) => `not a number${gotText(got)}`,
  float_type: (m, got) => `must be a number${gotText(got)}`,
  int_parsing: (m, got) => `must be a whole number${gotText(got)}`,
  int_type: (m, got) => `must be a whole number${gotText(got)}`,
  int_from_float: (m, got) => `must be a whole number${gotText(got)}`,
  finite_number: (m, got) => `must be a finite number${gotText(got)}`,
  bool_parsing: (m, got) => `must be true or false${gotText(got)}`,
  bool_type: (m, got) => `must be true or false${gotText(got)}`,
  string_type: (m, got) => `must be text${gotText(got)}`,
  list_type: () => "must be a list",
  dict_type: () => "must be an object {name: value}",
  extra_forbidden: (m) => `is not a field here${(/;(.*)$/.exec(m) || [])[1] ? `;${/;(.*)$/.exec(m)[1]}` : ""}`,
  literal_error: (m, got) => `must be one of ${m.replace(/^.*Input should be /, "")}${gotText(got)}`,
  enum: (m, got) => `must be one of ${m.replace(/^.*Input should be /, "")}${gotText(got)}`,
  string_too_short: (m, got) => PYDANTIC_WORDS.too_short(m, got),
  string_too_long: (m, got) => PYDANTIC_WORDS.too_long(m, got),
  value_error: (m) => (/Value error, /.test(m) ? m.replace(/^(.*?)Value error, /, "") : null),
};

/** The value the request sent at `loc` (["iterations"], ["cost", "effort_weight"]), if any. */
function sentAt(sent, loc) {
  let value = sent;
  for (const key of loc) {
    if (value === null || typeof value !== "object" || !(key in value)) return undefined;
    value = value[key];
  }
  return value;
}

/** One error entry's message in the app's words: "path: what is wrong, with the limit". */
export function plainMessage(entry, sent) {
  const loc = Array.isArray(entry.loc) ? entry.loc.filter((p) => p !== "body").map(String) : [];
  const raw = String(entry.msg ?? entry.message ?? JSON.stringify(entry));
  const path = loc.join(".");
  const bare = path && raw.startsWith(`${path}: `) ? raw.slice(path.length + 2) : raw;
  const words = PYDANTIC_WORDS[entry.type];
  let text = null;
  if (words && /^(Input should|List should|String should|Field required|Extra inputs|Value error|Dictionary should|Input is not|Input should be a finite)/.test(bare)) {
    text = words(bare, entry.type === "missing" ? undefined : sentAt(sent, loc));
  }
  const own = text ?? bare;
  return { field: loc, msg: path ? `${path}: ${own}` : own };
}

/** Turn FastAPI's error body into {message, fields}; `sent`: the request's body (to say what
 * was sent beside the limit it broke). */
export function parseErrorBody(status, body, sent) {
  const detail = body && body.detail !== undefined ? body.detail : body;
  if (Array.isArray(detail)) {
    const fields = detail.map((d) => (d && typeof d === "object" ? plainMessage(d, sent)
      : { field: [], msg: String(d) }));
    const named = (f) => !f.field.length || f.msg.startsWith(`${f.field.join(".")}:`) || f.msg.startsWith(`${f.field.at(-1)}:`);
    const message = fields.map((f) => (named(f) ? f.msg : `${f.field.join(".")}: ${f.msg}`)).join("; ");
    return { message: message || `HTTP ${status}`, fields };
  }
  if (typeof detail === "string") return { message: detail, fields: [] };
  if (detail && typeof detail === "object") return { message: JSON.stringify(detail), fields: [] };
  return { message: `HTTP ${status}`, fields: [] };
}

export async function request(method, path, body, { signal } = {}) {
  let response;
  try {
    response = await fetch(path, {
      method,
      signal,
      headers: body !== undefined ? { "Content-Type": "application/json" } : {},
      body: body !== undefined ? JSON.stringify(body) : undefined,
    });
  } catch (err) {
    if (err.name === "AbortError") throw err;
    throw new ApiError(0, "Cannot reach the server. Is the HeliTune service running?");
  }
  const text = await response.text();
  let data = null;
  if (text) {
    try { data = JSON.parse(text); } catch { data = text; }
  }
  if (!response.ok) {
    const { message, fields } = parseErrorBody(response.status, data, body);
    let prefix = "";
    if (response.status === 413) prefix = "Request too large: ";
    else if (response.status === 429 || response.status === 503) prefix = "Server busy: ";
    throw new ApiError(response.status, prefix + message, fields);
  }
  return data;
}

/**
 * GET a file the API sends as an attachment (a zip, say) and save it: fetch + Blob, so a refusal
 * comes back as an ApiError (the page shows it) instead of a saved error body, and the save goes
 * through a blob: URL, which the dashboard's Content-Security-Policy allows. Resolves to the file
 * name (the response's Content-Disposition, else `fallbackName`).
 */
export async function downloadFile(path, fallbackName = "download") {
  let response;
  try {
    response = await fetch(path);
  } catch {
    throw new ApiError(0, "Cannot reach the server. Is the HeliTune service running?");
  }
  if (!response.ok) {
    const text = await response.text();
    let data = null;
    try { data = text ? JSON.parse(text) : null; } catch { data = text; }
    const { message, fields } = parseErrorBody(response.status, data);
    const prefix = response.status === 429 || response.status === 503 ? "Server busy: " : "";
    throw new ApiError(response.status, prefix + message, fields);
  }
  const disposition = response.headers.get("content-disposition") || "";
  const name = (/filename="?([^";]+)"?/i.exec(disposition) || [])[1] || fallbackName;
  const url = URL.createObjectURL(await response.blob());
  const a = document.createElement("a");
  a.href = url;
  a.download = name;
  a.hidden = true;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10000);
  return name;
}

export const api = {
  get: (path, opts) => request("GET", path, undefined, opts),
  post: (path, body, opts) => request("POST", path, body, opts),
  del: (path, opts) => request("DELETE", path, undefined, opts),
};

/** ws:// or wss:// URL for a path relative to the page. */
export function wsUrl(path) {
  const url = new URL(path, location.href);
  url.protocol = location.protocol === "https:" ? "wss:" : "ws:";
  return url.href;
}

let openapiDoc = null;
/** The backend's OpenAPI document (null when it has none), fetched once. */
export function openapi() {
  openapiDoc ??= (async () => {
    try {
      const response = await fetch("openapi.json");
      return response.ok ? await response.json() : null;
    } catch {
      return null;
    }
  })();
  return openapiDoc;
}

/**
 * Whether the backend declares a route (from its OpenAPI document), so optional endpoints
 * can be probed without a 404 in the console. null: unknown (no OpenAPI document).
 */
export async function hasRoute(path) {
  const doc = await openapi();
  if (!doc) return null;
  return Object.hasOwn(doc.paths || {}, path);
}

/** The limits the service declares for a job's fields ({iterations: {minimum, maximum}, ...}),
 * so the form can name every out-of-range field at once before sending. */
export async function jobFieldLimits() {
  const doc = await openapi();
  const schema = doc?.components?.schemas?.JobCreate;
  const props = schema?.oneOf?.[0]?.properties || schema?.properties || {};
  const out = {};
  for (const [name, p] of Object.entries(props)) {
    if (p && (p.minimum !== undefined || p.maximum !== undefined)) out[name] = { minimum: p.minimum, maximum: p.maximum };
  }
  return out;
}

/**
 * A websocket that reconnects with back-off. onMessage gets parsed JSON; onState gets
 * "open" | "closed" | "reconnecting". Returns {close()}.
 */
export function openSocket(path, { onMessage, onState, reconnect = true, onClose } = {}) {
  let ws = null;
  let closedByUs = false;
  let delay = 500;
  let timer = null;
  const connect = () => {
    ws = new WebSocket(wsUrl(path));
    ws.onopen = () => { delay = 500; onState?.("open"); };
    ws.onmessage = (event) => {
      let msg;
      try { msg = JSON.parse(event.data); } catch { return; }
      onMessage?.(msg);
    };
    ws.onclose = (event) => {
      onClose?.(event);
      if (closedByUs || !reconnect) { onState?.("closed"); return; }
      onState?.("reconnecting");
      timer = setTimeout(connect, delay);
      delay = Math.min(delay * 2, 10000);
    };
    ws.onerror = () => { /* onclose follows; reported there */ };
  };
  connect();
  return {
    close() {
      closedByUs = true;
      clearTimeout(timer);
      if (ws && ws.readyState <= 1) ws.close();
    },
    get socket() { return ws; },
  };
}
