"""A simulated session as text for the terminal: windows, then time per level."""

from __future__ import annotations

from app.simulation.session import SimulatedSession

BAR = 40


def _clock(seconds: float) -> str:
    return f"{int(seconds // 60):02d}:{int(seconds % 60):02d}"


def format_session(session: SimulatedSession) -> str:
    space, patient = session.space, session.patient
    preferred = space.describe(session.preferred)
    lines = [
        f"Simulated session: protocol {session.protocol}, learner {session.learner}",
        f"Patient: {patient.personality} (EPI E = {patient.extraversion:.0f}), "
        f"{patient.rate:.1f} exercises/min when fresh at their preferred behaviour",
        "Preferred: " + ", ".join(f"{d['name']} {d['label']}" for d in preferred),
        "",
        f"{'time':>5}  {'behaviour':<54} {'kind':<5} {'ex.':>4} {'reward':>7}  gate after",
    ]
    for w in session.windows:
        labels = ", ".join(d["label"] for d in space.describe(w.behaviour))
        kind = "trial" if w.trial else "hold"
        gate = "adapt" if w.adapting else "hold"
        lines.append(
            f"{_clock(w.start):>5}  {labels:<54} {kind:<5} {w.exercises:>4} "
            f"{w.reward:>7.1f}  {gate}"
        )
        if w.iteration and "gradient" in w.iteration:
            steps = zip(space.names, w.iteration["step"], strict=True)
            step = ", ".join(f"{n} {s:+.2f}" for n, s in steps)
            lines.append(f"{'':>7}PGRL iteration {w.iteration['iteration']}: step {step}")
    lines.append("")
    lines.append("Time per level (* = the patient's preference):")
    shares = session.shares_at_level()
    for p, pref in zip(space.parameters, session.preferred, strict=True):
        lines.append(f"  {p.title}")
        for level, share in shares[p.name].items():
            label = p.describe(level)["label"]
            mark = "*" if level == pref else " "
            lines.append(f"   {mark} {label:<24} {'#' * round(share * BAR):<{BAR}} {share:6.1%}")
    total = session.seconds
    lines.append("")
    lines.append(
        f"Exercises: {session.exercises} in {total / 60:.0f} min "
        f"({session.exercises / (total / 60):.1f} per minute)"
    )
    final = space.describe(session.final)
    lines.append("Settled on: " + ", ".join(f"{d['name']} {d['label']}" for d in final))
    missed = [name for name, ok in session.final_matches().items() if not ok]
    lines.append(
        "Matches the patient's preference for every parameter"
        if not missed
        else f"Differs from the patient's preference in: {', '.join(missed)}"
    )
    return "\n".join(lines)
