"""Zoo-style hyperparameter files and commands."""
