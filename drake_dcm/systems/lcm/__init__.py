"""The LCM robot interface's systems, one per file."""
