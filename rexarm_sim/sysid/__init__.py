"""Measuring the twin against a real arm and correcting it from that arm's logs: bridge logs,
the excitation, the fit (mujoco.sysid) and shadow mode."""
