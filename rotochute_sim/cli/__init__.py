"""The `rotochute` command line: one module per subcommand, each a thin shell over the library."""
