"""The robot's side of the API: a simulated controller that follows a session's command."""
