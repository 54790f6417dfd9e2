// Who the session is for: only patients with a personality intake, and nobody chosen for the
// clinician; when the address asks for one who cannot have a session, why not.

import { field, h } from "../dom.js";

/** Why the patient the address asks for (`wanted`) cannot have a session, or null when they can. */
export function refusal(wanted, patients, ready) {
  if (!wanted || ready.some((p) => String(p.id) === wanted)) return null;
  const asked = patients.find((p) => String(p.id) === wanted);
  return h(
    "p",
    { class: "notice warning refused", role: "alert" },
    asked
      ? [
          `Patient ${asked.code} has no personality intake yet, so no session can be set up for them: the intake decides the robot's behaviours. `,
          h("a", { href: `#/patients/${asked.id}` }, `Record ${asked.code}'s intake`),
          " first, or choose another patient below.",
        ]
      : `There is no patient number ${wanted} among your patients. Choose a patient below.`,
  );
}

/** What the page says instead of a form when no patient has an intake. */
export function noPatientReady() {
  return h(
    "p",
    { class: "empty" },
    "No patient has a personality intake yet. ",
    h("a", { href: "#/patients" }, "Add a patient and record their intake"),
    " first: it picks the robot's parameter set.",
  );
}

/** The patient field over the `ready` patients, `wanted` chosen if it is one of them. */
export function patientChoice(ready, wanted) {
  // Nobody is chosen for the clinician: a session for the wrong patient is worse than a click.
  const select = h(
    "select",
    { name: "patient_id", required: true },
    h("option", { value: "" }, "Choose a patient…"),
    ready.map((p) => h("option", { value: p.id }, `${p.code} (${p.personality})`)),
  );
  if (wanted && ready.some((p) => String(p.id) === wanted)) select.value = wanted;
  return {
    el: field("Patient", select, { apiField: "patient_id", hint: "Patients with a personality intake." }),
    select,
    chosen: () => ready.find((p) => String(p.id) === select.value),
  };
}
