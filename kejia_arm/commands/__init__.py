"""One module per CLI subcommand (see kejia_arm.cli)."""
