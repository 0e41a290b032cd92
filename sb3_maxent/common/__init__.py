"""Pieces shared by every algorithm: temperature, schedules, losses, the off-policy base class."""
