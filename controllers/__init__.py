"""Controllers of the paper: online self-constructing FNN adaptive controller and PD baseline."""
