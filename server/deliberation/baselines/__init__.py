"""The baselines the MAXQ controller is measured against, in the same code: flat
Q-learning over the same state variables and rewards, and nearest-frontier exploration."""
