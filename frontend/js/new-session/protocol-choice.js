// The protocol, and the session's length, which follows the protocol unless the session is set
// up from an earlier one (`from`).

import { field, h } from "../dom.js";
import { checkedValue, radios } from "./radios.js";

/** The protocol radios: the earlier session's protocol, or the first, chosen. */
export function protocolChoice(protocols, from) {
  const el = radios(
    "protocol",
    protocols.map((p) => ({ value: p.name, label: p.title })),
    from ? from.protocol : protocols[0].name,
    "Protocol",
  );
  return {
    el,
    chosen: () => protocols.find((p) => p.name === checkedValue(el, "protocol")),
    onChange(handler) {
      for (const input of el.querySelectorAll('input[name="protocol"]')) input.addEventListener("change", handler);
    },
  };
}

/** The session length in minutes. */
export function sessionLength(from) {
  const minutes = h("input", { type: "number", name: "session_minutes", min: 1, max: 240, step: "any", required: true });
  return {
    el: field("Session length (minutes)", minutes, { apiField: "settings.session_minutes" }),
    /** Take the protocol's length when it changed, or when the field is still empty. */
    useProtocol(protocol, changed) {
      if (changed || minutes.value === "") minutes.value = from ? from.settings.session_minutes : protocol.session_minutes;
    },
    addTo(settings) {
      settings.session_minutes = Number(minutes.value);
    },
  };
}
