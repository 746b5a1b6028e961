"""Capture sessions: plans, the capture engine that matches frames, the repair pass."""
