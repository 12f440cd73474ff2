"""The TOML scenario format and the one validator used by scenario and sweep files."""
