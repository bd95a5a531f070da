"""The vehicle side of a link: the simulated vehicle endpoint. Imported only by the CLI."""
