"""granperc.stats: statistics over ensembles: finite-size scaling (:mod:`.fss`) and ensemble sizes
(:mod:`.ensemble_size`). Importing this package imports neither."""
