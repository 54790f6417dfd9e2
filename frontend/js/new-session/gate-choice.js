// The adaptation gate: when the robot holds its behaviour instead of trying others, and the
// threshold or share of the patient's best rate that goes with it.

import { field, h } from "../dom.js";

/** The gate, with the one of its two numbers that applies shown. */
export function gateChoice() {
  const gate = h(
    "select",
    { name: "gate" },
    h("option", { value: "auto" }, "auto: the patient's own best"),
    h("option", { value: "fixed" }, "fixed: a threshold I set"),
    h("option", { value: "off" }, "off: always adapt"),
  );
  const threshold = h("input", { type: "number", name: "threshold", min: 0.1, max: 600, step: "any", inputmode: "decimal" });
  const thresholdField = field("Threshold (exercises per minute)", threshold, {
    apiField: "settings.threshold",
    hint: "The robot holds its behaviour while the patient exercises at least this fast.",
  });
  const fraction = h("input", { type: "number", name: "gate_fraction", min: 0.05, max: 1, step: 0.05, value: 0.9 });
  const fractionField = field("Share of the best rate", fraction, {
    apiField: "settings.gate_fraction",
    hint: "0.9: the robot holds while the patient exercises at 90% of their own best rate or faster.",
  });
  const el = h(
    "div",
    { class: "row" },
    field("Adaptation gate", gate, {
      apiField: "settings.gate",
      hint: "While the patient does well, the robot holds its behaviour instead of trying others.",
    }),
    thresholdField,
    fractionField,
  );
  // A model-level error about the settings (e.g. the gate and its threshold) shows at the gate.
  gate.dataset.apiField = "settings";

  function sync() {
    thresholdField.hidden = gate.value !== "fixed";
    fractionField.hidden = gate.value !== "auto";
  }
  gate.addEventListener("change", sync);
  sync();

  return {
    el,
    /** The protocol's gate when the protocol changed (mitsunaga-proxemics: off, its PGRL adapts throughout). */
    useProtocol(protocol, changed) {
      if (changed && protocol.gate) {
        gate.value = protocol.gate;
        sync();
      }
    },
    addTo(settings) {
      settings.gate = gate.value;
      if (gate.value === "fixed") settings.threshold = threshold.value === "" ? null : Number(threshold.value);
      if (gate.value === "auto" && fraction.value !== "") settings.gate_fraction = Number(fraction.value);
    },
  };
}
