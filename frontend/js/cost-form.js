// A form for a job's or a campaign's `cost` (GET /api/cost-fields): one labelled input per cost
// field, made from the service's own list (heli_core.cost.CostSpec declares them once), so a new
// cost field appears here without a line of this file changing. A field that `needs` a switch
// is disabled while the switch is off.
import { h, readNumberField } from "./util.js";

export class CostForm {
  /**
   * @param {HTMLElement} container
   * @param {Array} fields CostField.to_dict() list
   * @param {{prefix: string, errorId?: Function, choiceLabels?: object, onChange?: Function}} opts
   *   prefix: the inputs' ids are `${prefix}-${name with dashes}`; errorId(name): the id of a
   *   field's error line; choiceLabels: {field: {value: label}} for choice fields.
   */
  constructor(container, fields, { prefix, errorId = (name) => `${prefix}-err-${name}`, choiceLabels = {}, onChange } = {}) {
    this.fields = fields;
    this.inputs = new Map();
    this.errors = new Map();
    container.replaceChildren();
    for (const field of fields) {
      const id = `${prefix}-${field.name.replaceAll("_", "-")}`;
      const errId = errorId(field.name);
      const hintId = `${id}-hint`;
      const described = `${hintId} ${errId}`;
      let input;
      if (field.kind === "bool") {
        input = h("input", { id, name: field.name, type: "checkbox", "aria-describedby": described });
        input.checked = Boolean(field.default);
      } else if (field.kind === "choice") {
        const labels = choiceLabels[field.name] || {};
        input = h("select", { id, name: field.name, "aria-describedby": described },
          field.choices.map((c) => h("option", { value: c, selected: c === field.default }, labels[c] || c.replaceAll("_", " "))));
      } else {
        input = h("input", {
          id, name: field.name, type: "number", inputmode: "decimal", step: "any", min: field.low ?? undefined,
          max: field.high ?? undefined, value: field.default ?? "", placeholder: field.nullable ? "none" : undefined,
          "aria-describedby": described,
        });
      }
      const label = h("label", { for: id, title: field.name }, field.label);
      const err = h("p", { class: "field-error", id: errId, "data-error-for": field.name });
      const hint = h("p", { class: "hint", id: hintId, title: field.description }, this.hintText(field));
      this.inputs.set(field.name, input);
      this.errors.set(field.name, err);
      input.addEventListener("input", () => { this.clearError(field.name); this.refresh(); onChange?.(); });
      input.addEventListener("change", () => { this.refresh(); onChange?.(); });
      container.append(h("div", { class: `field cost-field${field.kind === "bool" ? " field-check" : ""}` },
        field.kind === "bool" ? [input, label] : [label, input], hint, err));
    }
    this.refresh();
  }

  hintText(field) {
    const range = field.kind !== "float" ? "" : field.low !== null && field.high !== null
      ? ` ${field.low_open ? "(" : "["}${field.low}, ${field.high}]` : "";
    const empty = field.nullable ? "; empty: none" : "";
    return `${field.hint || field.description}.${range ? ` Range${range}` : ""}${empty}`;
  }

  /** Disable the fields whose switch (`needs`) is off. */
  refresh() {
    for (const field of this.fields) {
      if (!field.needs) continue;
      const needed = this.inputs.get(field.needs);
      if (needed) this.inputs.get(field.name).disabled = !needed.checked;
    }
  }

  /** {name: value} of every field; an empty optional number is null, an empty other one left
   * out (its default); a number the browser cannot read stays text, for the service to name. */
  values() {
    const out = {};
    for (const field of this.fields) {
      const input = this.inputs.get(field.name);
      if (field.kind === "bool") out[field.name] = input.checked;
      else if (input.disabled) continue; // its switch is off: the default
      else if (field.kind === "choice") out[field.name] = input.value;
      else {
        const raw = input.value.trim();
        if (raw === "") { if (field.nullable) out[field.name] = null; continue; }
        out[field.name] = Number.isFinite(Number(raw)) ? Number(raw) : raw;
      }
    }
    return out;
  }

  /** Every number field checked against its declared range: [{field: ["cost", name], msg}]. */
  check() {
    const problems = [];
    for (const field of this.fields.filter((f) => f.kind === "float")) {
      const input = this.inputs.get(field.name);
      if (input.value.trim() === "" && field.nullable) continue;
      // an empty field that cannot be "none" is refused, never sent as "use the default"
      const { error } = readNumberField(input, { name: field.name, min: field.low ?? undefined, max: field.high ?? undefined,
                                                 required: !field.nullable && !input.disabled });
      if (error) problems.push({ field: ["cost", field.name], msg: error });
      else if (field.low_open && Number(input.value) <= field.low) {
        problems.push({ field: ["cost", field.name], msg: `${field.name}: must be greater than ${field.low}` });
      }
    }
    return problems;
  }

  /** Show an error under a field; false if the form has no such field. */
  showError(name, message) {
    const err = this.errors.get(name);
    if (!err) return false;
    err.textContent = message;
    this.inputs.get(name).setAttribute("aria-invalid", "true");
    return true;
  }

  clearError(name) {
    const err = this.errors.get(name);
    if (err) err.textContent = "";
    this.inputs.get(name)?.removeAttribute("aria-invalid");
  }

  clearErrors() {
    for (const name of this.errors.keys()) this.clearError(name);
  }
}
