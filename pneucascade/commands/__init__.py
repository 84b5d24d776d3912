"""One module per CLI sub-command, each with ``run(args) -> int``."""
