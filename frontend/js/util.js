// Small DOM and formatting helpers shared by the tabs.

/** Create an element: h("button", {class: "x", onclick: fn}, "text", child, ...). */
export function h(tag, attrs = {}, ...children) {
  const el = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs || {})) {
    if (value === undefined || value === null || value === false) continue;
    if (key.startsWith("on") && typeof value === "function") {
      el.addEventListener(key.slice(2), value);
    } else if (key === "class") {
      el.className = value;
    } else if (key === "dataset") {
      Object.assign(el.dataset, value);
    } else if (value === true) {
      el.setAttribute(key, "");
    } else {
      el.setAttribute(key, String(value));
    }
  }
  for (const child of children.flat()) {
    if (child === null || child === undefined || child === false) continue;
    el.append(child instanceof Node ? child : document.createTextNode(String(child)));
  }
  return el;
}

export const $ = (sel, root = document) => root.querySelector(sel);
export const $$ = (sel, root = document) => Array.from(root.querySelectorAll(sel));

export function debounce(fn, ms) {
  let timer = null;
  const wrapped = (...args) => {
    clearTimeout(timer);
    timer = setTimeout(() => { timer = null; fn(...args); }, ms);
  };
  wrapped.cancel = () => { clearTimeout(timer); timer = null; };
  return wrapped;
}

/** Number with a sensible number of significant digits; "—" for null. */
export function fmt(value, digits = 4) {
  if (value === null || value === undefined || Number.isNaN(value)) return "—";
  if (!Number.isFinite(value)) return String(value);
  const abs = Math.abs(value);
  if (abs !== 0 && (abs >= 1e6 || abs < 1e-3)) return value.toExponential(digits - 1);
  return Number(value.toPrecision(digits)).toString();
}

export function fmtSeconds(s) {
  if (s === null || s === undefined) return "—";
  if (s < 60) return `${s.toFixed(s < 10 ? 1 : 0)} s`;
  const m = Math.floor(s / 60);
  return `${m} min ${Math.round(s - 60 * m)} s`;
}

/** Seconds between two ISO timestamps (or until now). */
export function secondsBetween(startIso, endIso) {
  if (!startIso) return null;
  const start = Date.parse(startIso);
  const end = endIso ? Date.parse(endIso) : Date.now();
  if (Number.isNaN(start) || Number.isNaN(end)) return null;
  return Math.max(0, (end - start) / 1000);
}

// Symbols as inline SVG: drawn by the page itself, so no glyph depends on a font the system
// may lack (Debian's Chromium drew U+23F3 as an empty box).
const SVG_NS = "http://www.w3.org/2000/svg";
const ICON_PATHS = {
  clock: ["M8 1.5a6.5 6.5 0 1 0 0 13a6.5 6.5 0 1 0 0-13z", "M8 4v4l3 2"],
  play: ["M4 2.5l9 5.5l-9 5.5z"],
  check: ["M2.5 8.5l3.5 3.5l7.5-8"],
  cross: ["M3.5 3.5l9 9M12.5 3.5l-9 9"],
  square: ["M3.5 3.5h9v9h-9z"],
  warn: ["M8 1.8l6.8 12H1.2z", "M8 6v4M8 11.6v.6"],
  star: ["M8 1.5l1.9 4.2l4.6.5l-3.4 3.1l1 4.5L8 11.5l-4.1 2.3l1-4.5L1.5 6.2l4.6-.5z"],
  dot: ["M8 4a4 4 0 1 0 0 8a4 4 0 1 0 0-8z"],
};
const FILLED = new Set(["play", "square", "star", "dot"]);

/** A 1em symbol (aria-hidden: the words beside it carry the meaning). */
export function icon(name, { hollow = false } = {}) {
  const svg = document.createElementNS(SVG_NS, "svg");
  svg.setAttribute("viewBox", "0 0 16 16");
  svg.setAttribute("class", `icon icon-${name}`);
  svg.setAttribute("aria-hidden", "true");
  svg.setAttribute("focusable", "false");
  for (const d of ICON_PATHS[name] || ICON_PATHS.dot) {
    const path = document.createElementNS(SVG_NS, "path");
    path.setAttribute("d", d);
    const fill = FILLED.has(name) && !hollow;
    path.setAttribute("fill", fill ? "currentColor" : "none");
    path.setAttribute("stroke", "currentColor");
    path.setAttribute("stroke-width", fill ? "1" : "1.8");
    path.setAttribute("stroke-linecap", "round");
    path.setAttribute("stroke-linejoin", "round");
    svg.append(path);
  }
  return svg;
}

// Status words with a symbol, so the state never depends on colour alone.
const STATUS_ICON = {
  queued: "clock", running: "play", completed: "check", failed: "cross", cancelled: "square", interrupted: "warn",
};
export function statusBadge(status) {
  return h("span", { class: `status status-${status}` }, icon(STATUS_ICON[status] || "dot"), " ", status);
}
export const ACTIVE_STATUSES = new Set(["queued", "running"]);

/** Trigger a download of a text blob. */
export function download(filename, text, type = "application/json") {
  const url = URL.createObjectURL(new Blob([text], { type }));
  const a = h("a", { href: url, download: filename });
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 1000);
}

// A colour-blind-safe palette (Okabe-Ito, its black a grey so that it shows on both themes) plus
// dash styles, so overlays differ in more than colour.
export const PALETTE = ["#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#999999", "#F0E442"];
export const DASHES = ["solid", "dash", "dot", "dashdot", "longdash", "longdashdot"];
export const SYMBOLS = ["circle", "square", "diamond", "triangle-up", "x", "cross", "star", "triangle-down"];

export function median(values) {
  if (!values.length) return null;
  const s = [...values].sort((a, b) => a - b);
  const m = Math.floor(s.length / 2);
  return s.length % 2 ? s[m] : (s[m - 1] + s[m]) / 2;
}

/**
 * Read a number field: {value} (undefined when left empty) or {error}. An unparsable entry is
 * an error, never another value (a number input reports "1e" as badInput with value "").
 * `required`: an empty field is an error too ("enter a number"), never a silent default.
 * @param {HTMLInputElement} input
 * @param {{name: string, integer?: boolean, min?: number, max?: number, required?: boolean}} rule
 */
export function readNumberField(input, { name, integer = false, min, max, required = false }) {
  const raw = input.value.trim();
  if (input.validity?.badInput) return { error: `${name}: not a number; enter a number${integer ? " (a whole number)" : ""}` };
  if (raw === "") return required ? { error: `${name}: required; enter a ${integer ? "whole number" : "number"}` } : { value: undefined };
  const value = Number(raw);
  if (!Number.isFinite(value)) return { error: `${name}: not a number (${JSON.stringify(raw)})` };
  if (integer && !Number.isInteger(value)) return { error: `${name}: must be a whole number, got ${raw}` };
  if (min !== undefined && min !== null && min !== "" && value < Number(min)) return { error: `${name}: must be at least ${min}, got ${raw}` };
  if (max !== undefined && max !== null && max !== "" && value > Number(max)) return { error: `${name}: must be at most ${max}, got ${raw}` };
  return { value };
}

/** A message without its leading "field: " (the field's own label already names it). */
export function withoutField(msg, field) {
  const prefix = `${field}: `;
  return msg.startsWith(prefix) ? msg.slice(prefix.length) : msg;
}
