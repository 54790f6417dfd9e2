// A new session: the patient, the protocol, its length and where the robot starts up front; the
// researcher's options (learner, window, gate, clock, seed, prior) under "Advanced"; then the
// device tokens, once.

import { ApiError, api, clearErrors, formError, showError } from "../api.js";
import { copyText, field, fill, h, uid } from "../dom.js";
import { valueInput, valueText } from "../parameters.js";
import { behaviourText, learners as loadLearners, protocols as loadProtocols, spaceOf } from "../store.js";

function radios(name, options, checked, legend, hint) {
  return h(
    "fieldset",
    { class: "radios" },
    h("legend", {}, legend),
    hint ? h("p", { class: "hint" }, hint) : null,
    options.map(({ value, label, note }) => {
      const id = uid(name);
      return h(
        "div",
        { class: "radio" },
        h("input", { type: "radio", name, id, value, checked: value === checked }),
        h("label", { for: id }, label, note ? h("span", { class: "hint" }, ` ${note}`) : null),
      );
    }),
  );
}

const checkedValue = (form, name) => (form.querySelector(`input[name="${name}"]:checked`) || {}).value;

function tokensPanel(created, patient) {
  const origin = location.origin;
  const command = `attune scale bridge --serial /dev/ttyUSB0 --server ${origin} --session ${created.id} --token ${created.scale_token}`;
  const copyRow = (label, value, name, long = false) => {
    // A long command wraps in a text area, so all of it can be read before it is run.
    const input = long
      ? h("textarea", { readonly: true, value, class: "mono", name, spellcheck: "false", rows: 3 })
      : h("input", { readonly: true, value, class: "mono", name, spellcheck: "false" });
    const status = h("span", { class: "copied", role: "status" });
    const button = h("button", { type: "button" }, "Copy");
    button.addEventListener("click", async () => {
      const ok = await copyText(value, input);
      status.textContent = ok ? "Copied." : "Select the text and copy it (Ctrl+C).";
    });
    return h("div", { class: "copy-row" }, field(label, input), h("div", { class: "copy-actions" }, button, status));
  };
  return h(
    "section",
    { class: "card tokens", "aria-labelledby": "tokens-title" },
    h("h2", { id: "tokens-title" }, `Session ${created.id} is ready for ${patient ? patient.code : "the patient"}`),
    h(
      "p",
      { class: "notice warning", role: "status" },
      h("strong", {}, "Shown only now: "),
      "the server keeps these device tokens hashed and cannot show them again. Copy them before you leave this page.",
    ),
    copyRow("Scale token", created.scale_token, "scale_token"),
    copyRow("Robot token", created.robot_token, "robot_token"),
    copyRow("Scale bridge command (run it on the computer the scale is plugged into)", command, "bridge_command", true),
    h(
      "p",
      { class: "hint" },
      `The robot reads what to do from ${origin}/api/sessions/${created.id}/robot-command with the header `,
      h("code", {}, "Authorization: Bearer <robot token>"),
      ".",
    ),
    h(
      "div",
      { class: "actions" },
      h("a", { class: "button primary", href: `#/sessions/${created.id}` }, "Open the live session"),
    ),
  );
}

/** Why the patient the address asks for cannot have a session, and what to do about it. */
function whyNot(wanted, patients) {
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

export async function render(view, _params, query) {
  const [patients, protocols, learners] = await Promise.all([api("GET", "/patients"), loadProtocols(), loadLearners()]);
  const ready = patients.filter((p) => p.personality);
  const fromId = query.get("from");
  const from = fromId ? await api("GET", `/sessions/${fromId}`) : null;
  const wanted = query.get("patient") || (from && String(from.patient_id));

  view.append(h("div", { class: "page-head" }, h("h1", {}, "New session")));
  const refused = wanted && !ready.some((p) => String(p.id) === wanted) ? whyNot(wanted, patients) : null;
  if (refused) view.append(refused);
  if (!ready.length) {
    view.append(
      h(
        "p",
        { class: "empty" },
        "No patient has a personality intake yet. ",
        h("a", { href: "#/patients" }, "Add a patient and record their intake"),
        " first: it picks the robot's parameter set.",
      ),
    );
    return null;
  }

  // Nobody is chosen for the clinician: a session for the wrong patient is worse than a click.
  const patient = h(
    "select",
    { name: "patient_id", required: true },
    h("option", { value: "" }, "Choose a patient…"),
    ready.map((p) => h("option", { value: p.id }, `${p.code} (${p.personality})`)),
  );
  if (wanted && ready.some((p) => String(p.id) === wanted)) patient.value = wanted;

  const protocol = radios(
    "protocol",
    protocols.map((p) => ({ value: p.name, label: p.title })),
    from ? from.protocol : protocols[0].name,
    "Protocol",
  );
  const learner = h(
    "select",
    { name: "learner" },
    learners.map((l) => h("option", { value: l.name }, l.name)),
  );
  learner.value = from ? from.learner : learners.some((l) => l.name === "thompson") ? "thompson" : learners[0].name;
  const learnerAbout = h("p", { class: "hint" });
  const minutes = h("input", { type: "number", name: "session_minutes", min: 1, max: 240, step: "any", required: true });
  const windowSeconds = h("input", { type: "number", name: "window_seconds", min: 5, max: 1800, step: "any", required: true });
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
  const perturbations = h("input", { type: "number", name: "perturbations", min: 1, max: 20, step: 1, value: 3 });
  const eta = h("input", { type: "number", name: "eta", min: 0.1, max: 10, step: "any", value: 1 });
  const gentle = h("input", { type: "checkbox", name: "gentle", id: uid("gentle") });
  const pgrlFields = h(
    "div",
    { class: "row" },
    field("Trials per iteration", perturbations, { apiField: "settings.perturbations" }),
    field("Step length (epsilons)", eta, { apiField: "settings.eta" }),
  );
  const thompsonFields = h(
    "div",
    { class: "check" },
    gentle,
    h("label", { for: gentle.id }, "Gentle: move each parameter at most one level per window"),
  );
  const clockChoice = radios(
    "clock",
    [
      { value: "live", label: "Live", note: "the server's clock: a real session with the patient" },
      { value: "simulated", label: "Simulated", note: "the client gives the time: demos, tests, replaying recorded data" },
    ],
    from ? from.clock : "live",
    "Clock",
  );
  const seed = h("input", { type: "number", name: "seed", min: 0, step: 1, inputmode: "numeric" });
  const startSlot = h("fieldset", { class: "start-from" });
  const priorSlot = h("fieldset", { class: "radios prior-from" });
  const submit = h("button", { type: "submit", class: "primary" }, "Create session");
  const advanced = h(
    "details",
    { class: "advanced" },
    h("summary", {}, "Advanced settings (research): learner, window, adaptation gate, clock, seed"),
    h("p", { class: "hint" }, "The defaults suit a clinic session with a patient; change them for a study or a demo."),
    h("div", { class: "row" }, h("div", { class: "field" }, field("Learner", learner, { apiField: "learner" }), learnerAbout)),
    pgrlFields,
    thompsonFields,
    h(
      "div",
      { class: "row" },
      field("Window (seconds)", windowSeconds, {
        apiField: "settings.window_seconds",
        hint: "The robot may change its behaviour after each window, judged by the exercises in it.",
      }),
    ),
    h("div", { class: "row" }, field("Adaptation gate", gate, {
        apiField: "settings.gate",
        hint: "While the patient does well, the robot holds its behaviour instead of trying others.",
      }), thresholdField, fractionField),
    priorSlot,
    clockChoice,
    h("div", { class: "row" }, field("Random seed (optional)", seed, { apiField: "settings.seed", hint: "To reproduce a session exactly." })),
  );
  const form = h(
    "form",
    { class: "card session-form", novalidate: true, "aria-label": "New session" },
    h(
      "div",
      { class: "row" },
      field("Patient", patient, { apiField: "patient_id", hint: "Patients with a personality intake." }),
      field("Session length (minutes)", minutes, { apiField: "settings.session_minutes" }),
    ),
    protocol,
    startSlot,
    advanced,
    h("div", { class: "actions" }, submit, formError()),
  );
  // A model-level error about the settings (e.g. the gate and its threshold) shows at the gate.
  gate.dataset.apiField = "settings";

  const protocolOf = () => protocols.find((p) => p.name === checkedValue(form, "protocol"));
  const patientOf = () => ready.find((p) => String(p.id) === patient.value);

  function syncDefaults(changedProtocol) {
    const p = protocolOf();
    if (changedProtocol || minutes.value === "") minutes.value = from ? from.settings.session_minutes : p.session_minutes;
    if (changedProtocol || windowSeconds.value === "") windowSeconds.value = from ? from.settings.window_seconds : p.window_seconds;
    // The protocol's gate (mitsunaga-proxemics: off, its PGRL adapts throughout).
    if (changedProtocol && p.gate) {
      gate.value = p.gate;
      syncGate();
    }
  }
  function syncGate() {
    thresholdField.hidden = gate.value !== "fixed";
    fractionField.hidden = gate.value !== "auto";
  }
  function syncLearner() {
    const l = learners.find((x) => x.name === learner.value);
    learnerAbout.textContent = l ? `${l.name}: ${l.summary}` : "";
    pgrlFields.hidden = learner.value !== "pgrl";
    thompsonFields.hidden = learner.value !== "thompson";
  }
  let space = [];
  async function syncStart() {
    const p = patientOf();
    if (!p) {
      space = [];
      fill(startSlot, h("legend", {}, "Starting behaviour"), h("p", { class: "hint" }, "Choose a patient first: their personality decides the robot's behaviours."));
      return;
    }
    space = await spaceOf(protocolOf().name, p.personality);
    const fromLevels = from && from.protocol === protocolOf().name ? Object.fromEntries(from.behaviour.map((b) => [b.name, b.level ?? b.value])) : null;
    fill(
      startSlot,
      h("legend", {}, "Starting behaviour"),
      fromLevels
        ? h("p", { class: "hint" }, `Starting from where session ${from.id} ended: ${behaviourText(from.behaviour)}.`)
        : h("p", { class: "hint" }, "The protocol's initial behaviour unless you choose otherwise."),
      h(
        "div",
        { class: "row" },
        space.map((param) => {
          const select = valueInput(param, { name: `start-${param.name}`, blank: `Initial: ${valueText(param, param.initial)}`, dataset: { parameter: param.name } });
          if (fromLevels && fromLevels[param.name]) select.value = String(fromLevels[param.name]);
          return field(param.title, select, { apiField: `settings.start.${param.name}` });
        }),
      ),
    );
  }

  // What the learner starts from: the server says what each choice would give, or why not.
  const priorText = (p) =>
    p.source === "patient"
      ? `what session${p.sessions.length > 1 ? "s" : ""} ${p.sessions.join(", ")} of this patient learnt`
      : p.source === "population"
        ? `what the clinic learnt from ${p.patients} other patients like this one (an aggregate)`
        : "nothing: a fresh start";
  async function syncPrior() {
    if (!patient.value) {
      fill(priorSlot, h("legend", {}, "Learner starts from"), h("p", { class: "hint" }, "Choose a patient first."));
      return;
    }
    const query = new URLSearchParams({ patient_id: patient.value, protocol: protocolOf().name, learner: learner.value });
    let choices;
    try {
      choices = await api("GET", `/priors?${query}`);
    } catch {
      fill(priorSlot);
      return;
    }
    const option = (value, label, choice) => {
      const id = uid("prior");
      return h(
        "div",
        { class: "radio" },
        h("input", { type: "radio", name: "prior", id, value, checked: value === "", disabled: choice && !choice.available }),
        h("label", { for: id }, label, h("span", { class: "hint" }, ` ${choice ? (choice.available ? priorText(choice) : choice.why) : ""}`)),
      );
    };
    fill(
      priorSlot,
      h("legend", {}, "Learner starts from"),
      h("p", { class: "hint", dataset: { apiField: "settings.prior" } }, `By default: ${priorText(choices.default)}.`),
      option("", "Default", null),
      option("patient", "This patient's last session", choices.patient),
      option("population", "The clinic's other patients", choices.population),
      option("none", "Nothing", { available: true, source: "none" }),
    );
  }

  for (const input of form.querySelectorAll('input[name="protocol"]')) {
    input.addEventListener("change", () => {
      syncDefaults(true);
      syncStart();
      syncPrior();
    });
  }
  patient.addEventListener("change", () => {
    syncStart();
    syncPrior();
  });
  gate.addEventListener("change", syncGate);
  learner.addEventListener("change", () => {
    syncLearner();
    syncPrior();
  });
  syncDefaults(false);
  syncGate();
  syncLearner();
  await Promise.all([syncStart(), syncPrior()]);

  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    clearErrors(form);
    if (!patient.value) {
      showError(form, new ApiError(422, "", [{ field: "patient_id", message: "Choose the patient this session is for." }]));
      return;
    }
    const settings = {
      session_minutes: Number(minutes.value),
      window_seconds: Number(windowSeconds.value),
      gate: gate.value,
    };
    if (gate.value === "fixed") settings.threshold = threshold.value === "" ? null : Number(threshold.value);
    if (gate.value === "auto" && fraction.value !== "") settings.gate_fraction = Number(fraction.value);
    if (learner.value === "pgrl") {
      if (perturbations.value !== "") settings.perturbations = Number(perturbations.value);
      if (eta.value !== "") settings.eta = Number(eta.value);
    }
    if (learner.value === "thompson" && gentle.checked) settings.gentle = true;
    if (seed.value !== "") settings.seed = Number(seed.value);
    const prior = checkedValue(form, "prior");
    if (prior) settings.prior = prior;
    // A start names every parameter: the ones left at "initial" take the protocol's initial level.
    const chosen = [...startSlot.querySelectorAll("[data-parameter]")].filter((select) => select.value);
    if (chosen.length) {
      settings.start = Object.fromEntries(space.map((param) => [param.name, param.initial]));
      for (const select of chosen) settings.start[select.dataset.parameter] = Number(select.value);
    }
    const body = {
      patient_id: Number(patient.value),
      protocol: protocolOf().name,
      learner: learner.value,
      clock: checkedValue(form, "clock"),
      settings,
    };
    submit.disabled = true;
    try {
      const created = await api("POST", "/sessions", body);
      const panel = tokensPanel(created, patientOf());
      form.replaceWith(panel);
      panel.querySelector("h2").setAttribute("tabindex", "-1");
      panel.querySelector("h2").focus();
    } catch (error) {
      showError(form, error, { 409: patient });
      // An error about an advanced setting must not hide in the closed section.
      const invalid = advanced.querySelector("[aria-invalid]");
      if (invalid) {
        advanced.open = true;
        form.querySelector("[aria-invalid]").focus();
      }
    } finally {
      submit.disabled = false;
    }
  });

  view.append(form);
  return null;
}
