// The new session's device tokens and the scale bridge's command, shown once: the server keeps
// the tokens hashed and cannot show them again.

import { copyText, field, h } from "../dom.js";

/** A read-only value with a Copy button that says whether the copy worked. */
export function copyRow(label, value, name, long = false) {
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
}

/** The panel for the `created` session (POST /api/sessions' answer) for `patient`. */
export function tokensPanel(created, patient) {
  const origin = location.origin;
  const command = `attune scale bridge --serial /dev/ttyUSB0 --server ${origin} --session ${created.id} --token ${created.scale_token}`;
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
