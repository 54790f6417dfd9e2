// What the learner starts from: the server says what each choice would give for this patient,
// protocol and learner (GET /api/priors), or why it is not available.

import { api } from "../api.js";
import { fill, h, uid } from "../dom.js";
import { checkedValue } from "./radios.js";

const priorText = (p) =>
  p.source === "patient"
    ? `what session${p.sessions.length > 1 ? "s" : ""} ${p.sessions.join(", ")} of this patient learnt`
    : p.source === "population"
      ? `what the clinic learnt from ${p.patients} other patients like this one (an aggregate)`
      : "nothing: a fresh start";

function option(value, label, choice) {
  const id = uid("prior");
  return h(
    "div",
    { class: "radio" },
    h("input", { type: "radio", name: "prior", id, value, checked: value === "", disabled: choice && !choice.available }),
    h("label", { for: id }, label, h("span", { class: "hint" }, ` ${choice ? (choice.available ? priorText(choice) : choice.why) : ""}`)),
  );
}

/** The prior radios, redrawn for the chosen `patientId()`, `protocol()` and `learner()`. */
export function priorChoice({ patientId, protocol, learner }) {
  const el = h("fieldset", { class: "radios prior-from" });

  async function refresh() {
    if (!patientId()) {
      fill(el, h("legend", {}, "Learner starts from"), h("p", { class: "hint" }, "Choose a patient first."));
      return;
    }
    const query = new URLSearchParams({ patient_id: patientId(), protocol: protocol().name, learner: learner() });
    let choices;
    try {
      choices = await api("GET", `/priors?${query}`);
    } catch {
      fill(el);
      return;
    }
    fill(
      el,
      h("legend", {}, "Learner starts from"),
      h("p", { class: "hint", dataset: { apiField: "settings.prior" } }, `By default: ${priorText(choices.default)}.`),
      option("", "Default", null),
      option("patient", "This patient's last session", choices.patient),
      option("population", "The clinic's other patients", choices.population),
      option("none", "Nothing", { available: true, source: "none" }),
    );
  }

  return {
    el,
    refresh,
    /** The clinician's choice; none when they left the default. */
    addTo(settings) {
      const prior = checkedValue(el, "prior");
      if (prior) settings.prior = prior;
    },
  };
}
