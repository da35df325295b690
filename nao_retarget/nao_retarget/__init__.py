"""NAO correspondence: predicted human postures to NAO H25 joint commands (issue 6, not built yet)."""
