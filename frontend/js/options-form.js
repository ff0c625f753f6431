// A form for the model options (GET /api/options): one labelled input per option, with its
// default and limits. A model profile (GET /api/profiles) is the base: choosing one fills the
// form with its values, and only the options changed from the profile's values are sent to
// the API beside the profile's name (individual options override the profile).
import { h } from "./util.js";

/** Fill a <select> with the model profiles (GET /api/profiles). */
export function fillProfileSelect(select, profiles) {
  select.replaceChildren(...profiles.map((p) => h("option", { value: p.name, title: p.description }, p.label)));
}

export class OptionsForm {
  /**
   * @param {HTMLElement} container
   * @param {Array} specs OptionSpec.to_dict() list
   * @param {{prefix: string, initial?: object, onChange?: Function, summary?: HTMLElement}} opts
   */
  constructor(container, specs, { prefix, initial = {}, onChange, summary } = {}) {
    this.specs = specs;
    this.inputs = new Map();
    this.errors = new Map();
    this.onChange = onChange;
    this.summary = summary;
    this.profile = null; // {name, label, options} the form's values start from; null: the defaults
    container.replaceChildren();
    for (const spec of specs) {
      const id = `${prefix}-opt-${spec.name}`;
      const errId = `${id}-err`;
      const hintId = `${id}-hint`;
      const value = spec.name in initial ? initial[spec.name] : spec.default;
      let input;
      if (spec.kind === "choice") {
        input = h("select", { id, name: spec.name, "aria-describedby": `${hintId} ${errId}` },
          spec.choices.map((c) => h("option", { value: c, selected: c === value }, c.replaceAll("_", " "))));
      } else if (spec.kind === "bool") {
        input = h("input", { id, name: spec.name, type: "checkbox", "aria-describedby": `${hintId} ${errId}` });
        input.checked = Boolean(value);
      } else {
        input = h("input", {
          id, name: spec.name, type: "number", step: "any", min: spec.low, max: spec.high,
          value, "aria-describedby": `${hintId} ${errId}`,
        });
      }
      const limits = spec.kind === "float" ? ` Range ${spec.low}..${spec.high}, default ${spec.default}.`
        : ` Default ${spec.default}.`;
      const err = h("p", { class: "field-error", id: errId });
      // a readable label with its unit (GET /api/options), the option's name as a tooltip
      const text = `${spec.label || spec.name}${spec.unit ? ` [${spec.unit}]` : ""}`;
      const label = h("label", { for: id, title: spec.name }, text);
      const field = h("div", { class: `field option-field kind-${spec.kind}` },
        spec.kind === "bool" ? [input, label] : [label, input],
        h("p", { class: "hint", id: hintId, title: spec.description }, `${spec.equation}.${limits}`),
        err);
      this.inputs.set(spec.name, input);
      this.errors.set(spec.name, err);
      input.addEventListener("change", () => this.changed());
      container.append(field);
    }
    this.updateSummary();
  }

  /** The value an option has when not edited: the profile's, else the option's default. */
  baseValue(spec) {
    const base = this.profile?.options || {};
    return spec.name in base ? base[spec.name] : spec.default;
  }

  /** Start from a profile: its values fill the form; options the user changed that the
   * profile does not set keep the user's value. */
  setProfile(profile) {
    const edited = this.values();
    for (const name of Object.keys(profile?.options || {})) delete edited[name];
    this.profile = profile;
    this.set(edited);
  }

  /** {name: value} of the options that differ from the profile's values; throws on a non-number. */
  values() {
    const out = {};
    for (const spec of this.specs) {
      const input = this.inputs.get(spec.name);
      let value;
      if (spec.kind === "bool") value = input.checked;
      else if (spec.kind === "choice") value = input.value;
      else {
        if (input.value.trim() === "") { value = this.baseValue(spec); }
        else {
          value = Number(input.value);
          if (!Number.isFinite(value)) value = input.value; // let the API name the problem
        }
      }
      if (value !== this.baseValue(spec)) out[spec.name] = value;
    }
    return out;
  }

  /** Show `values` (e.g. a job's options); the options not in it take the profile's value. */
  set(values) {
    for (const spec of this.specs) {
      const input = this.inputs.get(spec.name);
      const value = values && spec.name in values ? values[spec.name] : this.baseValue(spec);
      if (spec.kind === "bool") input.checked = Boolean(value);
      else input.value = value;
    }
    this.updateSummary();
  }

  setValue(name, value) {
    const input = this.inputs.get(name);
    if (!input) return;
    if (input.type === "checkbox") input.checked = Boolean(value); else input.value = value;
    this.updateSummary();
  }

  changed() {
    this.clearErrors();
    this.updateSummary();
    this.onChange?.(this.values());
  }

  updateSummary() {
    if (!this.summary) return;
    const changed = Object.keys(this.values());
    const base = this.profile ? `profile ${this.profile.name}` : "defaults";
    this.summary.textContent = changed.length ? `(${base}; ${changed.length} changed: ${changed.join(", ")})` : `(${base})`;
  }

  clearErrors() {
    for (const [name, err] of this.errors) {
      err.textContent = "";
      this.inputs.get(name).removeAttribute("aria-invalid");
    }
  }

  /** Show an API message next to an option; returns false if the name is not an option. */
  showError(name, msg) {
    const err = this.errors.get(name);
    if (!err) return false;
    err.textContent = msg;
    this.inputs.get(name).setAttribute("aria-invalid", "true");
    return true;
  }

  focus(name) { this.inputs.get(name)?.focus(); }
}
