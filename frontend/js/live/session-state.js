// The session's one state, in the words the page uses everywhere: each part shows its own
// aspect (who decides, whether the learner adapts) without repeating or contradicting it.

/** Whether the session has ended (GET /api/sessions/{id}: ended, the server's one word on it). */
export const hasEnded = (session) => session.ended;

const STATES = {
  created: "Not started",
  running: "Running",
  paused: "Paused",
  finished: "Finished",
  aborted: "Aborted",
};

/**
 * The page's state badge: [words, class]; a lost connection outranks a session that goes on.
 * ``lostWhy``: "database" when the server answers but its database does not (503).
 */
export function stateBadge(session, connection, lostWhy) {
  if (connection === "lost" && !hasEnded(session)) {
    return lostWhy === "database" ? ["Database unavailable", "status-lost"] : ["Connection lost", "status-lost"];
  }
  return [STATES[session.status] || session.status, `status-${session.status}`];
}

/** Who decides the robot's behaviour: the card's tag. */
export function deciderTag(session) {
  if (session.status === "created") return ["Starting behaviour", "tag-idle"];
  if (hasEnded(session)) return ["Where it ended", "tag-idle"];
  if (session.control === "override") return ["Set by hand", "tag-override"];
  if (session.control === "frozen") return ["Learning frozen", "tag-frozen"];
  return ["The learner decides", "tag-learner"];
}

/** Whether the learner may change the behaviour now: the adaptation card's headline. */
export function adaptationWords(session) {
  if (session.status === "created") return ["Begins with the session", ""];
  if (hasEnded(session)) return ["Session over", ""];
  if (session.status === "paused") return ["Waiting while paused", ""];
  if (session.control !== "learner") return ["Not adapting: " + deciderTag(session)[0].toLowerCase(), ""];
  return session.adapting ? ["Adapting", "adapting"] : ["Holding its behaviour", "holding"];
}

export const CONTROL_WORDS = {
  learner: "The learner decides the behaviour.",
  override: "Set by hand: the learner waits until you give control back.",
  frozen: "Learning frozen: the robot holds its behaviour.",
};

/** Whether motion capture scores each behaviour (Mitsunaga 2008) instead of the scale counting
 * exercises: the protocol's ``reward`` (GET /api/protocols). */
export const scoredByPose = (protocol) => Boolean(protocol) && protocol.reward === "pose";

/** Whether motion capture covered a closed behaviour (without samples it has no gaze share). */
export const isScored = (w) => w.gaze_fraction !== null && w.gaze_fraction !== undefined;

/** A closed behaviour's score in words: "R = 312 (movement 120 mm, gaze 0.78)". */
export const scoreText = (w) =>
  isScored(w) ? `R = ${Math.round(w.reward)} (movement ${Math.round(w.movement_mm)} mm, gaze ${w.gaze_fraction.toFixed(2)})` : "not scored (no motion-capture samples)";
