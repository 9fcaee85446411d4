"""The ecgrasp command-line interface (Typer). Thin: validate, call one library function, exit."""
