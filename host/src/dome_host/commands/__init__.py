"""One module per noun of the ``dome`` command."""
