"""The paper's loss terms, one pure function per file (no state, no device of their own)."""
