"""The user-facing ``snake`` command: it only dispatches to the subcommands of the packages."""
