"""granperc.generators: states made without a DEM run: random geometric graphs (:mod:`.rgg`) and dense
synthetic packings (:mod:`.synthetic`). Importing this package imports neither."""
