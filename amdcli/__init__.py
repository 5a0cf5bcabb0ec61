"""amdcli: the AMD long-tail trajectory prediction framework as a command-line tool."""

__version__ = "0.1.0"
