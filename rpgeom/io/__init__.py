"""Reading systems from text: the safe expression parser and TOML system files."""
