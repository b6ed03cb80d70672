"""Files written safely: atomic writes (:mod:`.atomic`) and folder locks (:mod:`.locks`), for run
folders and dataset roots alike. Standard library only."""
