"""The internal data format: every raw adapter writes it, every later stage reads only it."""
