"""Finding neighbours: the cell grid and the contact table with its history."""
