"""Thin Typer commands, one file per stage; each parses options and calls one library function."""
