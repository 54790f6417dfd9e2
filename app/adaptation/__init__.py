"""The adaptation engine: parameter spaces, protocols, learners, reward and gate (pure numpy)."""
