"""``pillarflow reproduce``: the paper's study replayed end to end on a virtual lab."""
