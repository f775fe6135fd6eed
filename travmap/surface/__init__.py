"""Surface texture: region masks, ISO 25178-2 parameters of one region, feature grids."""
