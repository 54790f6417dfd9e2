// Whether the robot, the scale and (in a session scored by it) motion capture are connected
// (GET /api/sessions/{id}: devices, refreshed by the stream's robot_status and *_health entries
// and the page's re-reads): shown before
// and during the session; once it has ended nothing waits for them, and "Not connected" would
// only alarm.

import { fill, h, zonedTime } from "../dom.js";
import { hasEnded } from "./session-state.js";

const WORDS = {
  robot: {
    ready: ["Ready", "It performs the behaviour shown."],
    behind: ["Behind", "It still performs an earlier behaviour."],
    unhealthy: ["Not working", "It reports a problem."],
    missing: ["Not connected", "Nothing heard from it for 15 s."],
  },
  scale: {
    ready: ["Ready", "Its bridge reports in."],
    unhealthy: ["Not working", "Its bridge reports a problem."],
    missing: ["Not connected", "Nothing heard from it for 15 s."],
  },
  mocap: {
    ready: ["Ready", "Its bridge reports in and posts frames."],
    unhealthy: ["Not working", "Its bridge reports a problem."],
    missing: ["Not connected", "Nothing heard from it for 15 s."],
  },
};
const NAMES = { robot: "the robot", scale: "the scale", mocap: "motion capture" };
const TITLES = { robot: "Robot", scale: "Scale", mocap: "Motion capture" };

/** The devices (by their words: "the robot", "the scale") the server has not heard from. */
export function missingDevices(session) {
  const devices = session.devices || {};
  return Object.keys(NAMES).filter((name) => devices[name] && devices[name].state === "missing").map((name) => NAMES[name]);
}

/** A line per device: its state, what that means, and when it was last heard from. */
export function readinessPart() {
  const el = h("dl", { class: "readiness", "aria-label": "Devices" });
  let drawn = "";
  function update({ session }) {
    const devices = session.devices;
    el.hidden = hasEnded(session);
    const key = JSON.stringify(devices ?? null);
    if (el.hidden || key === drawn) return;
    drawn = key;
    if (!devices) {
      console.warn("GET /api/sessions/{id} has no devices: robot and scale readiness cannot be shown");
      fill(el, h("dt", {}, "Devices"), h("dd", { class: "muted" }, "This server does not report them."));
      return;
    }
    fill(
      el,
      // Motion capture is null in a session it does not score.
      Object.keys(NAMES).filter((name) => name !== "mocap" || devices.mocap).map((name) => {
        const device = devices[name] || { state: "missing" };
        const [word, meaning] = WORDS[name][device.state] || [device.state, ""];
        return h(
          "div",
          { class: `device device-${device.state}`, dataset: { device: name } },
          h("dt", {}, TITLES[name]),
          h(
            "dd",
            {},
            h("span", { class: `badge device-state device-${device.state}` }, word),
            " ",
            h("span", { class: "hint" }, [meaning, device.detail ? ` ${device.detail.replace(/\.?$/, ".")}` : "", device.last_seen ? ` Last heard ${zonedTime(device.last_seen)}.` : ""].join("")),
          ),
        );
      }),
    );
  }
  return { el, update };
}
