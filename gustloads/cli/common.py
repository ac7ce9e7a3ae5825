"""What the command modules share: exit codes and click settings."""

EXIT_DIFFERENT = 1
EXIT_BAD_INPUT = 2
EXIT_CASES_FAILED = 3

CONTEXT = {"help_option_names": ["-h", "--help"]}
"""click context settings of every command."""
