// The session's device tokens, in the devices card: a clinician issues a new one when a token is
// lost or leaked (the old one stops working at once) or revokes one. Each asks first; a new
// token is shown once, as at creation (the server keeps only its hash).

import { api, formError, showIn } from "../api.js";
import { fill, h } from "../dom.js";
import { copyRow } from "../new-session/tokens.js";
import { hasEnded } from "./session-state.js";

const NAMES = { scale: "scale", robot: "robot", mocap: "motion-capture" };

/** The tokens' panel for the session of ``ctx``; ``update(view)`` hides it once it has ended. */
export function deviceTokensPart(ctx) {
  const devices = ["scale", "robot", ...(ctx.protocol && ctx.protocol.reward === "pose" ? ["mocap"] : [])];
  const body = h("div", { class: "device-tokens-body" });
  const error = formError();
  const shown = h("div", { class: "device-token-shown" });
  const el = h(
    "details",
    { class: "device-tokens" },
    h("summary", {}, "Advanced: device tokens"),
    h("p", { class: "hint" }, "A lost or leaked token: issue a new one. The old one stops working at once, and the device must be set up again with the new one."),
    body,
    error,
    shown,
  );
  let asking = null; // { device, kind: "new" | "revoke" }

  function command(device, token) {
    const origin = location.origin;
    if (device === "scale") return `attune scale bridge --serial /dev/ttyUSB0 --server ${origin} --session ${ctx.id} --token ${token}`;
    if (device === "robot") return `attune robot simulate --server ${origin} --session ${ctx.id} --token ${token}`;
    return null;
  }

  async function run(device, kind) {
    error.hidden = true;
    try {
      const answer = await api(kind === "new" ? "POST" : "DELETE", `/sessions/${ctx.id}/device-tokens/${device}`);
      asking = null;
      const name = NAMES[device];
      const line = command(device, answer.token);
      fill(
        shown,
        h("p", { class: "notice warning", role: "status" }, h("strong", {}, kind === "new" ? `New ${name} token, shown only now: ` : `The ${name} token is revoked: `), answer.detail, "."),
        kind === "new" ? copyRow(`New ${name} token`, answer.token, `new-${device}-token`) : null,
        kind === "new" && line ? copyRow("Its command", line, `new-${device}-command`, true) : null,
      );
    } catch (e) {
      showIn(error, e);
    }
    draw();
  }

  function draw() {
    const rows = devices.map((device) => {
      const name = NAMES[device];
      if (asking && asking.device === device) {
        const question =
          asking.kind === "new"
            ? `Issue a new ${name} token? The ${name} is refused until it is set up with it.`
            : `Revoke the ${name} token? The ${name} is refused until you issue a new one.`;
        const kind = asking.kind;
        return h(
          "div",
          { class: "confirm", role: "group", "aria-label": question },
          h("span", {}, question),
          h("button", { type: "button", class: "danger", onclick: () => run(device, kind) }, kind === "new" ? "Yes, issue a new token" : "Yes, revoke"),
          h("button", { type: "button", onclick: () => ((asking = null), draw()) }, "Keep the token"),
        );
      }
      return h(
        "div",
        { class: "button-row" },
        h("button", { type: "button", onclick: () => ((asking = { device, kind: "new" }), draw()) }, `New ${name} token`),
        h("button", { type: "button", onclick: () => ((asking = { device, kind: "revoke" }), draw()) }, `Revoke ${name} token`),
      );
    });
    fill(body, ...rows);
  }

  draw();
  function update(view) {
    el.hidden = hasEnded(view.session);
  }
  return { el, update };
}
