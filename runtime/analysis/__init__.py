"""Analyses of simulated series that belong to no family: power spectra and exponent fits."""
