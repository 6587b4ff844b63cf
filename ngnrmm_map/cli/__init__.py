"""Command-line interface: thin wrappers that parse, validate and call one library function."""
