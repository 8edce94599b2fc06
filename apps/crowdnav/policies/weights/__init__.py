"""Shipped SARL/RGL weights (`{policy}_n{N}.pt`), their JSON sidecars and the recorded
validation outcomes (`val_outcomes.json`); a package so that installs carry them."""
