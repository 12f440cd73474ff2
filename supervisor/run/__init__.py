"""Run control: launching processes, the barrier's Zenoh shell, the centralised runner, resume."""
