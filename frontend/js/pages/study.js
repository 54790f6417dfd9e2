// The study view: for a group of patients, time per level in each one's latest finished session,
// with each one's stated preference marked: Tapus 2008 Fig. 6-9 from our own data.

import { api } from "../api.js";
import { loadPlotly, purge, shares, studyChart } from "../charts.js";
import { learnedChart, within } from "../charts/learned-chart.js";
import { field, fill, h, uid } from "../dom.js";
import { binIndex, valueText } from "../parameters.js";
import { protocols as loadProtocols, protocolShort } from "../store.js";

// Level names as written ("Encouragement-based", not in capitals), wrapping at their spaces and
// hyphens: the table then fits a 768 px tablet with its "Prefers" column in view.
const LEVEL_HEAD = "text-transform: none; letter-spacing: 0; hyphens: manual; overflow-wrap: normal;";

/**
 * For a continuous parameter: each participant's learned value (the mean over their latest
 * session's last quarter, Mitsunaga 2008 Table II) against the preference and acceptable
 * interval they stated (Fig. 4-5), as a chart and a table; null for a parameter of levels.
 */
function learnedSection(chosen, timelines, name) {
  const param = timelines.get(chosen[0].session.id).parameters.find((p) => p.name === name);
  if (!param || param.trace !== "line") return null;
  const rows = chosen.map((c) => {
    const tl = timelines.get(c.session.id);
    const survey = tl.survey || {};
    return {
      code: c.patient.code,
      session: c.session.id,
      learned: tl.learned ? tl.learned[name] : null,
      preferred: survey.preferred ? survey.preferred[name] ?? null : null,
      acceptable: survey.acceptable ? survey.acceptable[name] || null : null,
    };
  });
  const judged = rows.filter((r) => within(r) !== null);
  const inside = judged.filter((r) => within(r)).length;
  const el = h("div", { class: "chart", id: "study-learned" });
  const section = h(
    "section",
    { class: "card", "aria-labelledby": "study-learned-title", "data-section": "learned" },
    h("h2", { id: "study-learned-title" }, `${param.title}: learned against preferred (${rows.length})`),
    h(
      "p",
      { class: "hint" },
      "Dots: what the robot learned, the mean over the last quarter of each participant's latest finished session (open: outside the acceptable interval). Crosses: the value they said they preferred; bands: the values they said were acceptable (Mitsunaga 2008 Fig. 4–5). ",
      judged.length ? `Learned within the acceptable interval for ${inside} of ${judged.length}.` : "No acceptable interval recorded yet.",
    ),
    el,
    h(
      "div",
      { class: "table-wrap" },
      h(
        "table",
        {},
        h("caption", { class: "visually-hidden" }, `${param.title}: learned against preferred per participant`),
        h(
          "thead",
          {},
          h(
            "tr",
            {},
            h("th", { scope: "col" }, "Participant"),
            h("th", { scope: "col", class: "num" }, "Learned"),
            h("th", { scope: "col", class: "num" }, "Prefers"),
            h("th", { scope: "col" }, "Acceptable"),
            h("th", { scope: "col" }, "Within"),
          ),
        ),
        h(
          "tbody",
          {},
          rows.map((r) =>
            h(
              "tr",
              {},
              h("th", { scope: "row" }, r.code, " ", h("a", { href: `#/sessions/${r.session}`, class: "small-link" }, `session ${r.session}`)),
              h("td", { class: "num" }, valueText(param, r.learned)),
              h("td", { class: "num" }, valueText(param, r.preferred)),
              h("td", {}, r.acceptable ? `${valueText(param, r.acceptable[0])} – ${valueText(param, r.acceptable[1])}` : "—"),
              h("td", {}, within(r) === null ? "—" : within(r) ? "yes" : "no"),
            ),
          ),
        ),
      ),
    ),
  );
  return { section, el, param, rows };
}

export async function render(view, _params, query) {
  loadPlotly().catch(() => {}); // start fetching the chart library while the data loads
  // GET /api/studies/participants: everyone with a finished session, newest first. A clinician
  // sees their patients' codes; a researcher only pseudonyms (docs/security.md), which also
  // choose the participants of the export.
  const [protocols, participants] = await Promise.all([loadProtocols(), api("GET", "/studies/participants")]);
  const patients = participants.map((p) => ({
    id: p.pseudonym,
    code: p.code ?? p.pseudonym,
    patientId: p.patient_id,
    personality: p.personality,
    sessions: p.sessions,
  }));
  const protocol = h("select", { name: "protocol" }, protocols.map((p) => h("option", { value: p.name }, protocolShort(p.name))));
  protocol.value = query.get("protocol") || protocols[0].name;
  const parameter = h("select", { name: "parameter" });
  const group = h("fieldset", { class: "patient-group" });
  const results = h("div", { "aria-live": "polite" });
  const status = h("p", { class: "hint", role: "status" });
  // GET /api/studies/export: every session of the chosen participants as tidy CSVs (a zip).
  const download = h("a", { class: "button", download: "", "data-export": "study" }, "Download study data");
  const downloadRow = h(
    "div",
    { class: "button-row" },
    download,
    h("span", { class: "hint" }, "A zip of CSV tables with a data dictionary: every session of the chosen participants, without notes."),
  );
  const timelines = new Map(); // session id -> timeline, fetched once

  const latestFinished = (id) => patients.find((p) => p.id === id)?.sessions.find((s) => s.protocol === protocol.value);

  function syncParameters() {
    const p = protocols.find((x) => x.name === protocol.value);
    const space = p.spaces.extrovert || Object.values(p.spaces)[0];
    const keep = parameter.value;
    fill(parameter, space.map((param) => h("option", { value: param.name }, param.title)));
    if (space.some((param) => param.name === keep)) parameter.value = keep;
  }

  function drawGroup() {
    const chosen = new Set(query.getAll("patient"));
    const remembered = new Set([...group.querySelectorAll("input:checked")].map((i) => i.value));
    const withSessions = patients
      .filter((p) => latestFinished(p.id))
      .sort((a, b) => a.code.localeCompare(b.code, undefined, { numeric: true }));
    const anyChecked = remembered.size > 0 || chosen.size > 0;
    fill(
      group,
      h("legend", {}, "Participants"),
      withSessions.length
        ? h(
            "div",
            { class: "check-grid" },
            withSessions.map((p) => {
              const id = uid("pt");
              const checked = anyChecked ? remembered.has(p.id) || chosen.has(p.id) || chosen.has(String(p.patientId)) : true;
              return h(
                "span",
                { class: "check" },
                h("input", { type: "checkbox", id, value: p.id, checked }),
                h("label", { for: id }, `${p.code} (${p.personality || "no intake"})`),
              );
            }),
          )
        : h("p", { class: "empty" }, "No patient has a finished session with this protocol yet."),
      withSessions.length
        ? h(
            "div",
            { class: "button-row" },
            h("button", { type: "button", onclick: () => setAll(true) }, "Select all"),
            h("button", { type: "button", onclick: () => setAll(false) }, "Select none"),
          )
        : null,
    );
  }

  function syncDownload() {
    const ids = [...group.querySelectorAll("input:checked")].map((i) => i.value);
    downloadRow.style.display = ids.length ? "" : "none"; // nothing chosen: nothing to download
    download.href = `/api/studies/export?participants=${ids.map(encodeURIComponent).join(",")}`;
  }

  function setAll(on) {
    for (const input of group.querySelectorAll("input[type=checkbox]")) input.checked = on;
    show();
  }

  let asked = 0;
  async function show() {
    const mine = ++asked;
    syncDownload();
    const picked = [...group.querySelectorAll("input:checked")].map((i) => patients.find((p) => p.id === i.value));
    const chosen = picked
      .map((p) => ({ patient: p, session: latestFinished(p.id) }))
      .filter((x) => x.session)
      .sort((a, b) => a.patient.code.localeCompare(b.patient.code, undefined, { numeric: true }));
    if (!chosen.length) {
      const any = group.querySelector("input[type=checkbox]");
      fill(results, any ? h("p", { class: "empty" }, "Choose at least one participant.") : null);
      return;
    }
    status.textContent = "Loading the sessions' timelines…";
    try {
      await Promise.all(
        chosen
          .filter((c) => !timelines.has(c.session.id))
          .map(async (c) => timelines.set(c.session.id, await api("GET", `/studies/sessions/${c.session.id}`))),
      );
    } catch (error) {
      if (mine === asked) fill(results, h("p", { class: "form-error", role: "alert" }, error.message));
      status.textContent = "";
      return;
    }
    if (mine !== asked) return;
    status.textContent = "";
    // Extroverts and introverts have different levels (Tapus 2008 Tables II-III): one chart each.
    const groups = new Map();
    for (const c of chosen) {
      const personality = c.session.personality;
      if (!groups.has(personality)) groups.set(personality, []);
      groups.get(personality).push(c);
    }
    const blocks = [];
    const charts = [];
    for (const [personality, members] of [...groups].sort((a, b) => a[0].localeCompare(b[0]))) {
      const t = timelines.get(members[0].session.id);
      const param = t.parameters.find((p) => p.name === parameter.value);
      if (!param) continue;
      const rows = members.map((m) => {
        const tl = timelines.get(m.session.id);
        const survey = tl.survey;
        return {
          code: m.patient.code,
          session: m.session.id,
          opens: m.patient.patientId !== null, // a researcher opens no session
          pct: shares(tl.seconds_at_level[param.name], param),
          preferred: survey && survey.preferred ? survey.preferred[param.name] : null,
        };
      });
      const el = h("div", { class: "chart", id: `study-${personality}` });
      charts.push([el, param, rows]);
      const said = (r) => r.preferred !== null && r.preferred !== undefined;
      const matches = rows.filter((r) => said(r) && r.pct.indexOf(Math.max(...r.pct)) === binIndex(param, r.preferred)).length;
      const stated = rows.filter(said).length;
      blocks.push(
        h(
          "section",
          { class: "card", "aria-labelledby": `${el.id}-title` },
          h("h2", { id: `${el.id}-title` }, `${param.title}: ${personality}s (${rows.length})`),
          h(
            "p",
            { class: "hint" },
            `Bars: the share of each participant's latest finished session spent at each level. Crosses: the level the participant said they preferred. `,
            stated ? `The robot spent the most time at the stated preference for ${matches} of ${stated}.` : "No survey recorded yet.",
          ),
          el,
          h(
            "div",
            { class: "table-wrap" },
            h(
              "table",
              {},
              h("caption", { class: "visually-hidden" }, `${param.title} per participant`),
              h(
                "thead",
                {},
                h(
                  "tr",
                  {},
                  h("th", { scope: "col" }, "Participant"),
                  param.bins.map((b) => h("th", { scope: "col", class: "num", style: LEVEL_HEAD }, b.label)),
                  h("th", { scope: "col" }, "Prefers"),
                ),
              ),
              h(
                "tbody",
                {},
                rows.map((r) =>
                  h(
                    "tr",
                    {},
                    h(
                      "th",
                      { scope: "row" },
                      r.code,
                      r.opens ? [" ", h("a", { href: `#/sessions/${r.session}`, class: "small-link" }, `session ${r.session}`)] : null,
                    ),
                    r.pct.map((v) => h("td", { class: "num" }, `${Math.round(v)}%`)),
                    h("td", {}, valueText(param, r.preferred)),
                  ),
                ),
              ),
            ),
          ),
        ),
      );
    }
    const learned = learnedSection(chosen, timelines, parameter.value);
    if (learned) blocks.push(learned.section);
    fill(results, blocks);
    for (const [el, param, rows] of charts) {
      studyChart(el, param, rows).catch((error) => fill(el, h("p", { class: "form-error", role: "alert" }, error.message)));
    }
    if (learned) {
      learnedChart(learned.el, learned.param, learned.rows).catch((error) => fill(learned.el, h("p", { class: "form-error", role: "alert" }, error.message)));
    }
  }

  const form = h(
    "form",
    { class: "card study-form", "aria-label": "Choose the study's participants", onsubmit: (e) => e.preventDefault() },
    h("div", { class: "row" }, field("Protocol", protocol), field("Parameter", parameter)),
    group,
    downloadRow,
    status,
  );
  protocol.addEventListener("change", () => {
    syncParameters();
    drawGroup();
    show();
  });
  parameter.addEventListener("change", show);
  group.addEventListener("change", show);

  view.append(
    h(
      "div",
      { class: "page-head" },
      h("div", {}, h("h1", {}, "Study"), h("p", { class: "muted" }, "Time per level in each participant's latest finished session, with their stated preference: Tapus 2008 Fig. 6–9 from our own data.")),
    ),
    form,
    results,
  );
  syncParameters();
  drawGroup();
  await show();
  return () => {
    for (const el of results.querySelectorAll(".chart")) purge(el);
  };
}
