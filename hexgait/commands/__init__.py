"""One module per `hexgait` subcommand: add_arguments(parser) and run(args)."""
