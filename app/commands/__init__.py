"""One module per sub-command; ``app.cli`` discovers them."""
