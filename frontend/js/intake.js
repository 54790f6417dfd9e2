// The personality intake: an IPIP questionnaire answered on screen, or EPI scores from paper.

import { api, clearErrors, formError, showError } from "./api.js";
import { field, fill, h, uid, zoned } from "./dom.js";

/** The result of an intake in words: score, class, the instrument's caveats and any flags. */
export function intakeResult(intake, instrument) {
  const range = instrument ? ` (${instrument.minimum}–${instrument.maximum})` : "";
  return h(
    "div",
    { class: "intake-result", dataset: { personality: intake.personality } },
    h(
      "p",
      { class: "result-line" },
      h("span", { class: `badge personality-${intake.personality}` }, intake.personality),
      ` Extraversion ${intake.extraversion}${range}; extrovert from ${intake.threshold}.`,
    ),
    h(
      "p",
      { class: "muted" },
      `${instrument ? instrument.title : intake.instrument}, version ${intake.version} · ${zoned(intake.created_at)}`,
      intake.instrument === "epi"
        ? ` · E ${intake.scores.E}, N ${intake.scores.N}, L ${intake.scores.L}`
        : "",
    ),
    intake.flags.length
      ? h(
          "ul",
          { class: "flags", "aria-label": "Warnings about this intake" },
          intake.flags.map((f) => h("li", { class: "flag", dataset: { code: f.code } }, h("strong", {}, "Check: "), f.message)),
        )
      : null,
    instrument && instrument.caveats.length
      ? h(
          "details",
          { class: "caveats" },
          h("summary", {}, "What this result does and does not mean"),
          h("ul", {}, instrument.caveats.map((c) => h("li", {}, c))),
        )
      : null,
  );
}

function questionnaire(instrument) {
  const groups = instrument.items.map((item) => {
    const name = uid(`item${item.number}`);
    return h(
      "fieldset",
      { class: "item", dataset: { item: item.number } },
      h("legend", {}, h("span", { class: "item-no" }, `${item.number}.`), ` I ${lowerFirst(item.text)}`),
      h(
        "div",
        { class: "choices" },
        instrument.responses.map((r) => {
          const id = uid("r");
          return h(
            "span",
            { class: "choice" },
            h("input", { type: "radio", name, id, value: r.value, required: true }),
            h("label", { for: id }, r.label),
          );
        }),
      ),
    );
  });
  const answers = () =>
    groups.map((g) => {
      const checked = g.querySelector("input:checked");
      return checked ? Number(checked.value) : null;
    });
  return { body: h("div", { class: "items" }, groups), answers, groups };
}

function lowerFirst(text) {
  // IPIP items are written as "Am the life of the party."; shown as "I am the life of the party."
  return text.charAt(0).toLowerCase() + text.slice(1);
}

function scaleScores(instrument) {
  const inputs = instrument.scales.map((scale) =>
    h("input", {
      type: "number",
      name: scale.key,
      min: scale.minimum,
      max: scale.maximum,
      step: 1,
      required: true,
      inputmode: "numeric",
      dataset: { apiField: `scores.${scale.key}` },
    }),
  );
  const body = h(
    "div",
    { class: "row" },
    instrument.scales.map((scale, i) =>
      field(`${scale.title} (${scale.key}), ${scale.minimum}–${scale.maximum}`, inputs[i], {
        apiField: `scores.${scale.key}`,
      }),
    ),
  );
  const scores = () =>
    Object.fromEntries(instrument.scales.map((s, i) => [s.key, inputs[i].value === "" ? null : Number(inputs[i].value)]));
  return { body, scores, inputs };
}

/**
 * The intake form for a patient; ``onRecorded(intake)`` runs once after the server scored it
 * (the caller shows the result and closes the form). Returns the element.
 */
export function intakeForm(patient, instruments, onRecorded) {
  const choice = h("select", { name: "instrument" });
  for (const i of instruments) {
    const label = i.kind === "questionnaire" ? `On screen: ${i.title}` : `From paper: ${i.title}`;
    choice.append(h("option", { value: i.name }, label));
  }
  const preferred = instruments.find((i) => i.kind === "questionnaire") || instruments[0];
  choice.value = preferred.name;
  const about = h("div", { class: "instrument-about" });
  const body = h("div");
  const submit = h("button", { type: "submit", class: "primary" }, "Score and save the intake");
  const form = h(
    "form",
    { class: "intake-form", novalidate: true, "aria-label": `Personality intake for ${patient.code}` },
    field("Instrument", choice),
    about,
    body,
    h("div", { class: "actions" }, submit, formError()),
  );
  // Focused when items lack an answer: the message is read out and scrolled into view.
  form.querySelector(".form-error").setAttribute("tabindex", "-1");
  let current = null;
  let saving = false; // one intake per press, however often the button is clicked

  function show() {
    const instrument = instruments.find((i) => i.name === choice.value);
    fill(
      about,
      h("p", { class: "instructions" }, instrument.instructions),
      h("p", { class: "citation muted" }, instrument.citation),
    );
    current = { instrument, ...(instrument.kind === "questionnaire" ? questionnaire(instrument) : scaleScores(instrument)) };
    fill(body, current.body);
    clearErrors(form);
  }
  choice.addEventListener("change", show);
  show();

  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    if (saving) return;
    clearErrors(form);
    const { instrument } = current;
    const payload = { instrument: instrument.name };
    if (instrument.kind === "questionnaire") {
      const answers = current.answers();
      const missing = answers.flatMap((a, i) => (a === null ? [i + 1] : []));
      current.groups.forEach((group, i) => group.classList.toggle("missing", missing.includes(i + 1)));
      if (missing.length) {
        const [first, ...others] = missing;
        const box = form.querySelector(".form-error");
        const rest = others.length ? `, nor item${others.length > 1 ? "s" : ""} ${others.join(", ")}` : "";
        box.textContent = `Item ${first} has no answer yet${rest}: every item needs one.`;
        box.hidden = false;
        box.focus();
        return;
      }
      payload.answers = answers;
    } else {
      payload.scores = current.scores();
    }
    saving = true;
    submit.disabled = true;
    let intake;
    try {
      intake = await api("POST", `/patients/${patient.id}/intake`, payload);
    } catch (error) {
      // The server names a wrong scale score by its key first: "N must be 0-24, not 30".
      const named = (e) => (current.inputs || []).find((input) => e.message.startsWith(`${input.name} `)) || null;
      showError(form, error, named);
      return;
    } finally {
      saving = false;
      submit.disabled = false;
    }
    onRecorded(intake);
  });
  return form;
}
