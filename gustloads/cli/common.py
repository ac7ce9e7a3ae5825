"""What the command modules share: exit codes and click settings."""

EXIT_DIFFERENT = 1
"""diff: a change beyond tolerance; info --verify: a checksum mismatch."""
EXIT_WARNINGS = 1
"""run --strict: the run is complete and ok, but some case carries a warning."""
EXIT_BAD_INPUT = 2
EXIT_CASES_FAILED = 3

CONTEXT = {"help_option_names": ["-h", "--help"]}
"""click context settings of every command."""
