// Approach: run the proxemics experiments (Millán-Arias et al.) in the background, see past
// runs and their figures, and plan a patient's approach with their own interaction distance.

import { api, clearErrors, formError, showError, showIn } from "../api.js";
import { field, fill, h, statusBadge, timeZoneName, when } from "../dom.js";

const POLL_MS = 700;

function select(name, options, value) {
  return h(
    "select",
    { name },
    options.map(([v, label]) => h("option", { value: v, selected: v === value }, label)),
  );
}

function number(name, value, min, max) {
  return h("input", { name, type: "number", min, max, step: 1, value, required: true, inputmode: "numeric" });
}

function what(run) {
  const s = run.spec;
  if (s.experiment === "grid") return `Grid world ${s.scenario}: ${s.agents} agents × ${s.steps} steps`;
  const who = run.patient ? `patient ${run.patient.patient_code} at ${run.patient.distance_m} m, ` : "";
  return `Robot approach (${s.env}): ${who}${s.agents} agents × ${s.episodes} episodes`;
}

function headline(run) {
  const r = run.summary;
  if (run.status === "failed") return run.error;
  if (!r) return "";
  if (run.spec.experiment === "grid") {
    return r.ping_only_in_target
      ? "PING valued above zero only in the target region"
      : `PING valued above zero in ${r.ping_above_zero_outside_target} cells outside the target region`;
  }
  const compliance = `${(100 * r.compliance).toFixed(1)} % of steps outside personal space`;
  return `${r.successes} of ${r.starts} starts succeed; ${compliance}`;
}

function progressCell(run) {
  if (run.status !== "running") return statusBadge(run.status);
  const pct = Math.round(100 * run.progress);
  return h(
    "div",
    {},
    h("progress", { max: 100, value: pct, "aria-label": `Run ${run.id} progress` }),
    h("span", { class: "muted" }, `${pct} %`),
  );
}

function runsTable(runs) {
  if (!runs.length) return h("p", { class: "empty" }, "No runs yet: start one above.");
  return h(
    "div",
    { class: "table-wrap" },
    h(
      "table",
      {},
      h("caption", { class: "visually-hidden" }, "Approach runs, newest first"),
      h("thead", {}, h("tr", {}, ["Run", "What", `Started (${timeZoneName()})`, "Status", "Result", ""].map((t) => h("th", { scope: "col" }, t || h("span", { class: "visually-hidden" }, "Actions"))))),
      h(
        "tbody",
        {},
        runs.map((run) =>
          h(
            "tr",
            {},
            h("td", {}, `Run ${run.id}`),
            h("td", {}, what(run)),
            h("td", {}, when(run.created_at)),
            h("td", {}, progressCell(run)),
            h("td", {}, headline(run)),
            h(
              "td",
              { class: "row-actions" },
              run.status === "finished"
                ? h("a", { href: `#/approach?run=${run.id}`, "aria-label": `Show the figures of run ${run.id}` }, "Figures")
                : null,
            ),
          ),
        ),
      ),
    ),
  );
}

function figures(run) {
  return h(
    "section",
    { class: "card", "aria-labelledby": "figures-title" },
    h("h2", { id: "figures-title" }, `Run ${run.id}: ${what(run)}`),
    h("p", { class: "hint" }, headline(run)),
    h(
      "div",
      { class: "approach-figures" },
      Object.entries(run.figures).map(([kind, name]) =>
        h("img", { src: `/api/approach/runs/${run.id}/figures/${encodeURIComponent(name)}`, alt: `${kind} figure of run ${run.id}`, loading: "lazy" }),
      ),
    ),
  );
}

function experimentForm(onStarted) {
  const experiment = select("experiment", [["grid", "Grid world, Q-learning (Sec. 5.1)"], ["train", "Robot approach, A2C (Sec. 5.2)"]], "grid");
  const scenario = select("scenario", [["S1", "S1: the issuer says 0"], ["S2", "S2: at random"], ["S3", "S3: the distance"]], "S3");
  const env = select("env", [["uncomfortable", "Uncomfortable region (PING)"], ["disagreement", "Disagreement area (STOP)"]], "uncomfortable");
  const agents = number("agents", 20, 1, 100);
  const steps = number("steps", 10000, 1, 50000);
  const episodes = number("episodes", 50, 1, 2000);
  const seed = number("seed", 7, 0, 4294967295);
  const gridFields = [field("Issuer's answer", scenario, { apiField: "scenario" }), field("Steps per agent", steps, { apiField: "steps" })];
  const trainFields = [field("Problem", env, { apiField: "env" }), field("Episodes", episodes, { apiField: "episodes" })];
  const error = formError();
  const button = h("button", { type: "submit", class: "primary" }, "Run the experiment");
  const form = h(
    "form",
    { class: "approach-form", novalidate: true },
    field("Experiment", experiment, { apiField: "experiment" }),
    gridFields,
    trainFields,
    field("Agents", agents, { apiField: "agents", hint: "trained at once" }),
    field("Seed", seed, { apiField: "seed" }),
    error,
    h("div", { class: "button-row" }, button),
  );
  const showKind = () => {
    for (const f of gridFields) f.hidden = experiment.value !== "grid";
    for (const f of trainFields) f.hidden = experiment.value !== "train";
  };
  experiment.addEventListener("change", showKind);
  showKind();
  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    clearErrors(form);
    const body = { experiment: experiment.value, agents: Number(agents.value), seed: Number(seed.value) };
    if (experiment.value === "grid") Object.assign(body, { scenario: scenario.value, steps: Number(steps.value) });
    else Object.assign(body, { env: env.value, episodes: Number(episodes.value) });
    button.disabled = true;
    try {
      onStarted(await api("POST", "/approach/runs", body));
    } catch (err) {
      showError(form, err);
    } finally {
      button.disabled = false;
    }
  });
  return form;
}

function patientForm(patients, chosen, onStarted) {
  if (!patients.length) return h("p", { class: "empty" }, "No patients yet.");
  const patient = select("patient", patients.map((p) => [String(p.id), p.code]), chosen || String(patients[0].id));
  const info = h("p", { class: "hint", "aria-live": "polite" });
  const error = formError();
  const button = h("button", { type: "submit", class: "primary" }, "Plan the approach");
  const form = h("form", { novalidate: true }, field("Patient", patient), info, error, h("div", { class: "button-row" }, button));
  const show = async () => {
    clearErrors(form);
    fill(info, "…");
    try {
      const plan = await api("GET", `/approach/patients/${patient.value}`);
      if (plan.session_id === null) {
        button.disabled = true;
        fill(info, `Patient ${plan.patient_code} has no finished session with an interaction distance yet.`);
        return;
      }
      button.disabled = false;
      const m = plan.metres_per_unit;
      fill(
        info,
        `Session ${plan.session_id} settled on ${plan.distance_m} m: the robot keeps out of ${plan.distance_m} m ` +
          `(personal space) and may stop up to ${(plan.radii.target_radius * m).toFixed(2)} m away.`,
      );
    } catch (err) {
      showIn(error, err);
    }
  };
  patient.addEventListener("change", show);
  show();
  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    button.disabled = true;
    try {
      onStarted(await api("POST", `/approach/patients/${patient.value}/runs`, {}));
    } catch (err) {
      showError(form, err);
    } finally {
      button.disabled = false;
    }
  });
  return form;
}

export async function render(view, params, query) {
  const [runs, patients] = await Promise.all([api("GET", "/approach/runs"), api("GET", "/patients")]);
  const list = h("div", {});
  const shown = h("div", {});
  const runId = query.get("run");
  let timer = null;

  async function refresh() {
    const latest = await api("GET", "/approach/runs");
    fill(list, runsTable(latest));
    if (timer && !latest.some((r) => r.status === "running")) {
      clearInterval(timer);
      timer = null;
    }
  }
  function poll() {
    if (!timer) timer = setInterval(() => refresh().catch(() => {}), POLL_MS);
  }
  const started = () => {
    refresh();
    poll();
  };

  fill(list, runsTable(runs));
  if (runs.some((r) => r.status === "running")) poll();
  if (runId) {
    const run = runs.find((r) => String(r.id) === runId);
    fill(shown, run && run.status === "finished" ? figures(run) : h("p", { class: "empty" }, `Run ${runId} has no figures to show.`));
  }
  fill(
    view,
    h(
      "div",
      { class: "page-head" },
      h("div", {}, h("h1", {}, "Approach"), h("p", { class: "muted" }, "Learning to approach without invading personal space (Millán-Arias et al.)")),
    ),
    h(
      "div",
      { class: "two-col" },
      h("section", { class: "card", "aria-labelledby": "run-title" }, h("h2", { id: "run-title" }, "Run an experiment"), experimentForm(started)),
      h(
        "section",
        { class: "card", "aria-labelledby": "plan-title" },
        h("h2", { id: "plan-title" }, "A patient's approach"),
        h("p", { class: "hint" }, "Trains the approach with the interaction distance the patient's sessions settled on as personal space."),
        patientForm(patients, query.get("patient"), started),
      ),
    ),
    h("section", { class: "card", "aria-labelledby": "runs-title" }, h("h2", { id: "runs-title" }, "Past runs"), list),
    shown,
  );
  return () => {
    if (timer) clearInterval(timer);
  };
}
