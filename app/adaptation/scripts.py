"""What the robot says, per therapy style (Tapus 2008, Sec. IV-B and Table II).

The register runs from coach-like (loud, fast, blunt) to nurturing (quiet, gentle,
empathetic), as the paper describes. The lines are Attune's own.
"""

EXTROVERT_STYLES: dict[str, tuple[str, ...]] = {
    "Coach-like": (
        "Move! Move! Keep those pencils going!",
        "Faster! You've got more in you than that!",
        "No stopping now. Next one, go!",
        "Push it! Every pencil counts!",
        "Come on, pick up the pace!",
    ),
    "Very challenging": (
        "I bet you can't beat your last minute. Prove me wrong!",
        "That was good. Now do it faster.",
        "Let's see ten more before I count to thirty.",
        "Is that your best? Show me your best.",
        "You're ahead of the target. Stay there!",
    ),
    "Stimulating": (
        "Great rhythm! Let's keep this energy up.",
        "You're really moving now. Fantastic!",
        "Look at that pile grow. Keep it coming!",
        "Nice and steady, and a little quicker if you can.",
        "This is going really well. On to the next one!",
    ),
    "Encouragement-based": (
        "Well done, that's the way to do it.",
        "You're doing great. Keep going.",
        "Good work. One more after this one.",
        "That's it, nice and smooth.",
        "I can see you're getting stronger.",
    ),
}

INTROVERT_STYLES: dict[str, tuple[str, ...]] = {
    "Supportive": (
        "You're doing well. Keep going at your own pace.",
        "That's good work. I'm right here with you.",
        "Nicely done. Take the next one when you're ready.",
        "You can do this. One pencil at a time.",
        "Good. Let's carry on together.",
    ),
    "Educative": (
        "Try to reach a little further with each move.",
        "Lift the pencil, turn your wrist, and place it gently.",
        "Moving slowly and smoothly helps your arm the most.",
        "Remember to keep your shoulder relaxed.",
        "Each repetition helps your brain relearn the movement.",
    ),
    "Comforting": (
        "It's all right to go slowly.",
        "Don't worry about the pace. You're doing fine.",
        "Take a breath whenever you need one.",
        "There's no hurry. I'm glad you're here.",
        "That's lovely, just like that.",
    ),
    "Nurturing": (
        "I'm glad you are working so well.",
        "I'm here for you.",
        "Please continue just like that.",
        "I hope it's not too hard for you.",
        "You're being very patient with yourself. That's wonderful.",
    ),
}

# Tapus 2008, Experiment 2: one scenario per personality, recorded in four voices.
CHALLENGE_SCENARIO: tuple[str, ...] = (
    "Let's see how many pencils you can move this time!",
    "Good pace. Can you go a little faster?",
    "You're beating your last round. Keep it up!",
    "Don't slow down now, you're nearly there!",
    "That's the spirit. Another one!",
)

NURTURING_SCENARIO: tuple[str, ...] = (
    "Take your time, you're doing very well.",
    "I'm here with you. Keep going gently.",
    "That's lovely. Just like that.",
    "I hope this isn't too tiring for you.",
    "You're working so well today.",
)
