// Light and dark themes: the system's choice (prefers-color-scheme) unless the user picks one
// with the toggle (kept in localStorage). Charts read their colours from the CSS variables
// (chartColors) and redraw on the "theme" event.
import { bus } from "./store.js";
import { $ } from "./util.js";

const KEY = "helitune.theme";
const media = window.matchMedia("(prefers-color-scheme: dark)");

/** "light" or "dark": the stored choice, else the system's. */
export function currentTheme() {
  const stored = localStorage.getItem(KEY);
  if (stored === "light" || stored === "dark") return stored;
  return media.matches ? "dark" : "light";
}

function apply() {
  const theme = currentTheme();
  document.documentElement.dataset.theme = theme;
  const button = $("#theme-toggle");
  if (button) {
    button.setAttribute("aria-pressed", String(theme === "dark"));
    button.textContent = theme === "dark" ? "Light theme" : "Dark theme";
  }
  bus.emit("theme", theme);
}

/** The colours charts use, from the CSS variables of the current theme. */
export function chartColors() {
  const css = getComputedStyle(document.documentElement);
  const v = (name, fallback) => css.getPropertyValue(name).trim() || fallback;
  return { paper: v("--card", "#fff"), ink: v("--ink", "#1d2430"), grid: v("--grid", "#e5e9ef"), zero: v("--zero", "#ccc") };
}

export function initTheme() {
  apply();
  media.addEventListener("change", apply);
  $("#theme-toggle")?.addEventListener("click", () => {
    localStorage.setItem(KEY, currentTheme() === "dark" ? "light" : "dark");
    apply();
  });
}
