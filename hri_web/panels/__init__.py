"""The views of one viser tab: map, sensors, prompts, control, status and session."""
