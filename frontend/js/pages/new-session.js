// A new session: the patient, the protocol, its length and where the robot starts up front; the
// researcher's options (learner, window, gate, clock, seed, prior) under "Advanced"; then the
// device tokens, once. The parts are in frontend/js/new-session/; this module wires them.

import { ApiError, api, clearErrors, formError, showError } from "../api.js";
import { h } from "../dom.js";
import { learners as loadLearners, protocols as loadProtocols } from "../store.js";
import { advancedSettings } from "../new-session/advanced.js";
import { noPatientReady, patientChoice, refusal } from "../new-session/patient-choice.js";
import { priorChoice } from "../new-session/prior-choice.js";
import { protocolChoice, sessionLength } from "../new-session/protocol-choice.js";
import { startChoice } from "../new-session/start-choice.js";
import { tokensPanel } from "../new-session/tokens.js";

export async function render(view, _params, query) {
  const [patients, protocols, learners] = await Promise.all([api("GET", "/patients"), loadProtocols(), loadLearners()]);
  const ready = patients.filter((p) => p.personality);
  const fromId = query.get("from");
  const from = fromId ? await api("GET", `/sessions/${fromId}`) : null;
  const wanted = query.get("patient") || (from && String(from.patient_id));

  view.append(h("div", { class: "page-head" }, h("h1", {}, "New session")));
  const refused = refusal(wanted, patients, ready);
  if (refused) view.append(refused);
  if (!ready.length) {
    view.append(noPatientReady());
    return null;
  }

  const patient = patientChoice(ready, wanted);
  const protocol = protocolChoice(protocols, from);
  const length = sessionLength(from);
  const start = startChoice(from, { patient: patient.chosen, protocol: protocol.chosen });
  const prior = priorChoice({ patientId: () => patient.select.value, protocol: protocol.chosen, learner: () => advanced.learner.name() });
  const advanced = advancedSettings(learners, from, prior.el);
  const submit = h("button", { type: "submit", class: "primary" }, "Create session");
  const form = h(
    "form",
    { class: "card session-form", novalidate: true, "aria-label": "New session" },
    h("div", { class: "row" }, patient.el, length.el),
    protocol.el,
    start.el,
    advanced.el,
    h("div", { class: "actions" }, submit, formError()),
  );

  function useProtocol(changed) {
    length.useProtocol(protocol.chosen(), changed);
    advanced.useProtocol(protocol.chosen(), changed);
  }
  protocol.onChange(() => {
    useProtocol(true);
    start.refresh();
    prior.refresh();
  });
  patient.select.addEventListener("change", () => {
    start.refresh();
    prior.refresh();
  });
  advanced.learner.onChange(prior.refresh);
  useProtocol(false);
  await Promise.all([start.refresh(), prior.refresh()]);

  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    clearErrors(form);
    if (!patient.select.value) {
      showError(form, new ApiError(422, "", [{ field: "patient_id", message: "Choose the patient this session is for." }]));
      return;
    }
    const settings = {};
    length.addTo(settings);
    advanced.addTo(settings);
    prior.addTo(settings);
    start.addTo(settings);
    const body = {
      patient_id: Number(patient.select.value),
      protocol: protocol.chosen().name,
      learner: advanced.learner.name(),
      clock: advanced.clock(),
      settings,
    };
    submit.disabled = true;
    try {
      const created = await api("POST", "/sessions", body);
      const panel = tokensPanel(created, patient.chosen());
      form.replaceWith(panel);
      panel.querySelector("h2").setAttribute("tabindex", "-1");
      panel.querySelector("h2").focus();
    } catch (error) {
      showError(form, error, { 409: patient.select });
      // An error about an advanced setting must not hide in the closed section.
      if (advanced.revealInvalid()) form.querySelector("[aria-invalid]").focus();
    } finally {
      submit.disabled = false;
    }
  });

  view.append(form);
  return null;
}
