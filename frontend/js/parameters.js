// A parameter as the API describes it (GET /api/protocols, /timeline): its axis, bins and how a
// value is entered. Levels and continuous values go through these same few functions.

import { h } from "./dom.js";

const decimalsOf = (step) => Math.max(0, Math.min(3, Math.round(-Math.log10(step || 1))));

/** A value in words: the level's label, or the number with the parameter's unit. */
export function valueText(parameter, value) {
  if (value === null || value === undefined || value === "") return "—";
  const choice = (parameter.entry.choices || []).find((c) => c.value === Number(value));
  if (choice) return choice.label;
  const unit = parameter.unit ? ` ${parameter.unit}` : "";
  return `${Number(value).toFixed(decimalsOf(parameter.entry.step))}${unit}`;
}

/** The index of the histogram bin a value falls in. */
export function binIndex(parameter, value) {
  const k = parameter.bins.findIndex((b) => Number(value) < b.high);
  return k < 0 ? parameter.bins.length - 1 : k;
}

/**
 * An input for a value of ``parameter``: a list of its levels, or a number within its bounds.
 * ``value()`` on the returned element reads it as a number (NaN when empty).
 */
export function valueInput(parameter, { name, current = null, required = false, blank = null, dataset = {} } = {}) {
  const entry = parameter.entry;
  let input;
  if (entry.input === "choice") {
    input = h(
      "select",
      { name, required, dataset },
      blank === null ? null : h("option", { value: "" }, blank),
      entry.choices.map((c) => h("option", { value: c.value, selected: c.value === current }, c.label)),
    );
  } else {
    input = h("input", {
      type: "number",
      name,
      required,
      min: entry.min,
      max: entry.max,
      step: entry.step,
      inputmode: "decimal",
      placeholder: blank === null ? entry.hint : blank,
      value: current === null || current === undefined ? "" : String(current),
      title: entry.hint,
      dataset,
    });
  }
  input.readValue = () => (input.value === "" ? NaN : Number(input.value));
  return input;
}
